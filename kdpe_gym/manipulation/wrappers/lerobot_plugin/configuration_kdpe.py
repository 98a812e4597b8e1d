"""The ``kdpe`` LeRobot policy type: a diffusion checkpoint plus a test-time selector.

Fields are LeRobot CLI options (``--policy.<field>=...``). The policy is training-free: it loads
the Diffusion Policy checkpoint named by ``checkpoint`` and, at every decision, samples
``population_size`` trajectories and executes the one the selector picks.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from kdpe_gym.selection import SELECTORS


@PreTrainedConfig.register_subclass("kdpe")
@dataclass
class KDPESelectionConfig(PreTrainedConfig):
    """Options of the ``kdpe`` policy.

    Attributes:
        checkpoint: folder of a LeRobot diffusion checkpoint (``kdpe-gym train --out``).
        selector: ``kdpe``, ``tr-kdpe``, ``kdpe-ood`` or ``dp`` (uniform draw from the population).
        population_size: trajectories sampled per decision (N).
        sigma_pos, sigma_rot, sigma_grip: kernel bandwidths (metres, radians, gripper units).
        noise_scheduler: ``DDIM`` or ``DDPM`` at evaluation time.
        num_inference_steps: denoising steps.
        seed: first episode seed of the noise schedule (episodes are numbered from it).
    """

    checkpoint: str | None = None
    selector: str = "kdpe"
    population_size: int = 100
    sigma_pos: float = 0.05
    sigma_rot: float = 0.25
    sigma_grip: float = 1.0
    noise_scheduler: str = "DDIM"
    num_inference_steps: int = 10
    seed: int = 0
    push_to_hub: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        key = self.selector.lower().replace("_", "-")
        if key not in SELECTORS:
            raise ValueError(
                f"--policy.selector={self.selector!r} is unknown; choose one of {sorted(SELECTORS)}"
            )
        self.selector = key
        if self.population_size < 1:
            raise ValueError(f"--policy.population_size must be >= 1, got {self.population_size}")

    def get_optimizer_preset(self):
        """KDPE has nothing to train; train the diffusion checkpoint instead."""
        raise ValueError(
            "the kdpe policy is a test-time selection method with no trainable parameters of its "
            "own; train a diffusion policy (`kdpe-gym train`) and evaluate it with "
            "--policy.type=kdpe"
        )

    def get_scheduler_preset(self):
        """No learning-rate schedule: nothing is trained."""
        return None

    def validate_features(self) -> None:
        """The checkpoint is required; its own features are authoritative."""
        if not self.checkpoint:
            raise ValueError(
                "--policy.checkpoint is required: the folder of a diffusion checkpoint written by "
                "`kdpe-gym train --out`"
            )

    @property
    def observation_delta_indices(self) -> None:
        """Observation history is kept by the policy itself at evaluation time."""
        return None

    @property
    def action_delta_indices(self) -> None:
        """Not used: the policy is not trained on datasets."""
        return None

    @property
    def reward_delta_indices(self) -> None:
        """Not used."""
        return None
