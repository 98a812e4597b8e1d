"""The ``kdpe`` LeRobot policy: :class:`~kdpe_gym.manipulation.wrappers.policies.SelectionPolicy`
as a
``PreTrainedPolicy``, so LeRobot's own eval loop runs DP / KDPE / Tr-KDPE / KDPE-OOD.

The processors of this policy (``processor_kdpe``) only batch and move observations: the
diffusion checkpoint's normalization happens inside the sampler, so selection sees actions in
their physical units.
"""

from __future__ import annotations

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from kdpe_gym.manipulation.wrappers.lerobot_plugin.configuration_kdpe import KDPESelectionConfig
from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler
from kdpe_gym.selection import ActionLayout, Bandwidths, make_selector


class KDPESelectionPolicy(PreTrainedPolicy):
    """A diffusion checkpoint sampled in populations and filtered by a selector."""

    config_class = KDPESelectionConfig
    name = "kdpe"

    def __init__(self, config: KDPESelectionConfig, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        self.config = config
        sampler = DiffusionPopulationSampler.from_pretrained(
            config.checkpoint,
            noise_scheduler=config.noise_scheduler,
            num_inference_steps=config.num_inference_steps,
            device=config.device,
        )
        # Registered as a submodule so ``.to(device)`` and ``.eval()`` reach the diffusion model.
        self.diffusion_policy = sampler.policy
        layout = ActionLayout()
        bandwidths = Bandwidths(config.sigma_pos, config.sigma_rot, config.sigma_grip)
        selector = make_selector(config.selector, layout, bandwidths, seed=config.seed)
        self.selection = SelectionPolicy(
            sampler, selector, config.population_size, seed=config.seed, layout=layout
        )
        self._episodes = 0
        self._needs_seeds = True

    def get_optim_params(self) -> dict:
        """Nothing to optimise (see :meth:`KDPESelectionConfig.get_optimizer_preset`)."""
        return {}

    def reset(self) -> None:
        """New episodes: LeRobot calls this before each batch of rollouts.

        Episodes are numbered across batches (seed, seed + 1, ...) so each one gets its own
        noise schedule, identical for every selector evaluated with the same seed.
        """
        self._needs_seeds = True

    def _start_episodes(self, batch_size: int) -> None:
        first = self.config.seed + self._episodes
        self.selection.reset(seed=list(range(first, first + batch_size)))
        self._episodes += batch_size
        self._needs_seeds = False

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict | None]:
        """Not trainable: raises with what to do instead."""
        raise ValueError(
            "the kdpe policy has no training loss; train the diffusion checkpoint with "
            "`kdpe-gym train` and evaluate it with --policy.type=kdpe"
        )

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """(B, n_action_steps, D): the chunk chosen for ``batch`` seen as a fresh episode start
        (the observation repeated over the history); the rollout state is left untouched."""
        sampler = self.selection.sampler
        keys = list(sampler.input_features)
        obs = {k: torch.as_tensor(batch[k]).float() for k in keys}
        history = {
            k: v.unsqueeze(1).expand(-1, sampler.n_obs_steps, *v.shape[1:]) for k, v in obs.items()
        }
        rows = history[keys[0]].shape[0]
        seeds = [self.config.seed + b for b in range(rows)]
        executed, selections = self.selection.choose(history, seeds, [0] * rows)
        chunks = [
            sel.take(candidates) for sel, candidates in zip(selections, executed, strict=True)
        ]
        return torch.stack(chunks)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """(B, D) the next action; a new population every ``n_action_steps`` calls."""
        if self._needs_seeds:
            first_key = next(iter(self.selection.adapter.input_features))
            self._start_episodes(int(batch[first_key].shape[0]))
        return self.selection.act_lerobot(batch)

    @property
    def records(self):
        """The :class:`~kdpe_gym.manipulation.wrappers.policies.DecisionRecord` of each decision
        so far."""
        return self.selection.records
