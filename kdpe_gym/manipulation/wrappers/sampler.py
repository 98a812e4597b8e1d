"""Population samplers: N action trajectories for one observation, in one batched model run.

A sampler knows nothing about selection. It takes a LeRobot-format observation batch —
``{"observation.state": (B, n_obs_steps, S), "observation.environment_state": ...,
"observation.images.<camera>": (B, n_obs_steps, C, H, W) float in [0, 1]}``, *unnormalized* —
and returns a :class:`Population` of ``(B, N, H, D)`` unnormalized actions plus the slice of the
horizon that will be executed.

:class:`DiffusionPopulationSampler` implements it for LeRobot ``DiffusionPolicy`` checkpoints:
the observation is normalized and encoded once per batch row, the global conditioning is
repeated N times, and all B·N trajectories are denoised together. The noise scheduler (DDPM or
DDIM) and its number of steps are chosen at evaluation time, independently of training.

Noise is drawn from one ``torch.Generator`` per batch row (see :func:`decision_generator`), so a
scene's noise does not depend on how many environments run beside it.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from kdpe_gym.contracts.features import (
    ACTION,
    IMAGE_FEATURE_PREFIX,
    OBS_ENV_STATE,
    OBS_IMAGES,
    OBS_STATE,
)
from kdpe_gym.manipulation.policies.checkpoints import resolve_checkpoint

ACTION_KEY = ACTION
STATE_KEY = OBS_STATE
ENV_STATE_KEY = OBS_ENV_STATE
IMAGE_PREFIX = IMAGE_FEATURE_PREFIX
SCHEDULERS = ("DDPM", "DDIM")
POLICY_TYPES = ("diffusion", "diffusion_min_range", "diffusion_transformer")
"""Checkpoint types the sampler loads: LeRobot's UNet policy, and kdpe-gym's UNet with a
minimum normalization range and transformer (:mod:`kdpe_gym.manipulation.policies`)."""


def _policy_class(kind: str):
    """The LeRobot policy class of a checkpoint whose ``config.json`` says ``type: kind``."""
    from lerobot.policies.factory import get_policy_class

    import kdpe_gym.manipulation.policies  # noqa: F401  (registers kdpe-gym's types with LeRobot)

    return get_policy_class(kind)


@dataclass(frozen=True)
class Population:
    """N sampled trajectories per observation.

    Attributes:
        actions: (B, N, H, D) unnormalized actions over the full prediction horizon.
        executed: the horizon indices that are executed (``n_obs_steps - 1`` to
            ``n_obs_steps - 1 + n_action_steps``), the slice selectors score.
    """

    actions: torch.Tensor
    executed: slice

    @property
    def executed_actions(self) -> torch.Tensor:
        """(B, N, n_action_steps, D): the actions that would run, one row per trajectory."""
        return self.actions[:, :, self.executed]


@runtime_checkable
class PopulationSampler(Protocol):
    """Anything that samples N trajectories per observation (diffusion, flow matching, ...)."""

    @property
    def n_obs_steps(self) -> int:
        """How many consecutive observations one decision conditions on."""
        ...

    @property
    def n_action_steps(self) -> int:
        """How many actions of each trajectory are executed before re-planning."""
        ...

    @property
    def action_dim(self) -> int:
        """D, the width of one action."""
        ...

    @property
    def input_features(self) -> dict[str, tuple[int, ...]]:
        """Observation keys the sampler needs, with the per-step shape of each."""
        ...

    def sample(
        self,
        observation: Mapping[str, torch.Tensor],
        n: int,
        generator: torch.Generator | Sequence[torch.Generator] | None = None,
    ) -> Population:
        """Sample ``n`` trajectories for each of the B observations in ``observation``."""
        ...


def decision_generator(
    episode_seed: int, decision_step: int, device: torch.device | str = "cpu"
) -> torch.Generator:
    """A torch generator seeded from (episode seed, decision index).

    Every method evaluated on the same episode seed sees the same noise at the same decision,
    which is the thesis' protocol for comparing selectors on identical populations.
    """
    if episode_seed < 0 or decision_step < 0:
        raise ValueError(
            f"episode_seed and decision_step must be non-negative, got {episode_seed}, "
            f"{decision_step}"
        )
    state = np.random.SeedSequence([int(episode_seed), int(decision_step)]).generate_state(2)
    seed = (int(state[0]) << 32 | int(state[1])) & ((1 << 63) - 1)
    generator = torch.Generator(device=torch.device(device))
    generator.manual_seed(seed)
    return generator


def _row_generators(
    generator: torch.Generator | Sequence[torch.Generator] | None, batch: int
) -> list[torch.Generator] | None:
    if generator is None:
        return None
    if isinstance(generator, torch.Generator):
        return [generator] * batch
    generators = list(generator)
    if len(generators) != batch:
        raise ValueError(
            f"got {len(generators)} generators for a batch of {batch} observations; pass one "
            "torch.Generator per batch row (or a single one for all rows)"
        )
    return generators


class DiffusionPopulationSampler:
    """Populations from a LeRobot ``DiffusionPolicy`` and its pre/post processors.

    Args:
        policy: a LeRobot ``DiffusionPolicy`` (``policy.diffusion`` is the model).
        preprocessor: the checkpoint's policy preprocessor (normalizes observations).
        postprocessor: the checkpoint's policy postprocessor (unnormalizes actions).
        noise_scheduler: ``"DDPM"`` or ``"DDIM"``; ``None`` keeps the checkpoint's.
        num_inference_steps: denoising steps; ``None`` keeps the checkpoint's (or, if it has
            none, the number of training timesteps).
    """

    def __init__(
        self,
        policy: torch.nn.Module,
        preprocessor,
        postprocessor,
        noise_scheduler: str | None = None,
        num_inference_steps: int | None = None,
    ) -> None:
        diffusion = getattr(policy, "diffusion", None)
        if diffusion is None or not hasattr(diffusion, "unet"):
            raise TypeError(
                f"DiffusionPopulationSampler needs a LeRobot DiffusionPolicy, got "
                f"{type(policy).__name__}; load the checkpoint with DiffusionPolicy.from_pretrained"
            )
        self.policy = policy.eval()
        self.config = policy.config
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        name = (noise_scheduler or self.config.noise_scheduler_type).upper()
        if name not in SCHEDULERS:
            raise ValueError(
                f"noise_scheduler must be one of {SCHEDULERS}, got {noise_scheduler!r}"
            )
        self.scheduler_name = name
        steps = num_inference_steps or self.config.num_inference_steps
        self.num_inference_steps = int(steps or self.config.num_train_timesteps)
        if not 1 <= self.num_inference_steps <= self.config.num_train_timesteps:
            raise ValueError(
                f"num_inference_steps must be in [1, {self.config.num_train_timesteps}] (the "
                f"training timesteps), got {self.num_inference_steps}"
            )
        self.scheduler = self._make_scheduler(name)

    @classmethod
    def from_pretrained(
        cls,
        checkpoint: str | Path,
        noise_scheduler: str | None = None,
        num_inference_steps: int | None = None,
        device: str | torch.device | None = None,
    ) -> DiffusionPopulationSampler:
        """Load a LeRobot diffusion checkpoint (``save_pretrained`` + processors) of a type in
        :data:`POLICY_TYPES`: a policy folder or a LeRobot run directory (its last
        checkpoint), as written by ``kdpe-gym train`` with either engine or ``lerobot-train``."""
        from lerobot.policies.factory import make_pre_post_processors

        path = resolve_checkpoint(checkpoint)
        config_file = path / "config.json"
        kind = json.loads(config_file.read_text()).get("type")
        if kind not in POLICY_TYPES:
            raise ValueError(
                f"{path} holds a {kind!r} policy; the diffusion sampler loads checkpoints of type "
                f"{' or '.join(map(repr, POLICY_TYPES))}"
            )
        policy = _policy_class(kind).from_pretrained(str(path))
        target = torch.device(device) if device is not None else torch.device("cpu")
        policy.to(target)
        policy.config.device = target.type
        overrides = {"device_processor": {"device": str(target)}}
        preprocessor, postprocessor = make_pre_post_processors(
            policy.config, pretrained_path=str(path), preprocessor_overrides=overrides
        )
        return cls(policy, preprocessor, postprocessor, noise_scheduler, num_inference_steps)

    def _make_scheduler(self, name: str):
        from diffusers.schedulers.scheduling_ddim import DDIMScheduler
        from diffusers.schedulers.scheduling_ddpm import DDPMScheduler

        c = self.config
        kwargs = {
            "num_train_timesteps": c.num_train_timesteps,
            "beta_start": c.beta_start,
            "beta_end": c.beta_end,
            "beta_schedule": c.beta_schedule,
            "clip_sample": c.clip_sample,
            "clip_sample_range": c.clip_sample_range,
            "prediction_type": c.prediction_type,
        }
        return DDPMScheduler(**kwargs) if name == "DDPM" else DDIMScheduler(**kwargs)

    @property
    def device(self) -> torch.device:
        """Where the model's parameters live."""
        return next(self.policy.parameters()).device

    @property
    def n_obs_steps(self) -> int:
        """Observations per decision (the checkpoint's ``n_obs_steps``)."""
        return int(self.config.n_obs_steps)

    @property
    def n_action_steps(self) -> int:
        """Actions executed per decision (the checkpoint's ``n_action_steps``)."""
        return int(self.config.n_action_steps)

    @property
    def horizon(self) -> int:
        """H, the length of each sampled trajectory."""
        return int(self.config.horizon)

    @property
    def action_dim(self) -> int:
        """D, read from the checkpoint's ``action`` feature."""
        return int(self.config.output_features[ACTION_KEY].shape[0])

    @property
    def executed(self) -> slice:
        """Horizon indices executed at each decision."""
        start = self.n_obs_steps - 1
        return slice(start, start + self.n_action_steps)

    @property
    def input_features(self) -> dict[str, tuple[int, ...]]:
        """The checkpoint's observation keys and per-step shapes."""
        return {k: tuple(v.shape) for k, v in self.config.input_features.items()}

    def _normalized_observation(
        self, observation: Mapping[str, torch.Tensor]
    ) -> dict[str, torch.Tensor]:
        missing = [k for k in self.input_features if k not in observation]
        if missing:
            raise KeyError(
                f"observation lacks {missing}; the checkpoint needs {sorted(self.input_features)}"
                f" and got {sorted(observation)}"
            )
        batch = {}
        for key, shape in self.input_features.items():
            value = torch.as_tensor(observation[key], dtype=torch.float32)
            expected = (self.n_obs_steps, *shape)
            if value.ndim != len(expected) + 1 or tuple(value.shape[1:]) != expected:
                raise ValueError(
                    f"{key} must have shape (B, {', '.join(map(str, expected))}), got "
                    f"{tuple(value.shape)}"
                )
            batch[key] = value
        processed = self.preprocessor(batch)
        return {k: processed[k].to(self.device) for k in self.input_features}

    @torch.no_grad()
    def encode(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, cond_dim) global conditioning for B observations: the encoders run once."""
        batch = self._normalized_observation(observation)
        image_keys = list(self.config.image_features)
        if image_keys:
            batch[OBS_IMAGES] = torch.stack([batch[k] for k in image_keys], dim=-4)
        return self.policy.diffusion._prepare_global_conditioning(batch)

    @torch.no_grad()
    def denoise(
        self, global_cond: torch.Tensor, generators: list[torch.Generator] | None, n: int
    ) -> torch.Tensor:
        """(B·N, H, D) normalized samples, N per conditioning row, in one batched run."""
        b = global_cond.shape[0]
        shape = (n, self.horizon, self.action_dim)
        dtype = global_cond.dtype
        if generators is None:
            noise = torch.randn((b * n, *shape[1:]), dtype=dtype, device=self.device)
        else:
            noise = torch.cat(
                [
                    torch.randn(shape, generator=g, dtype=dtype, device=g.device).to(self.device)
                    for g in generators
                ]
            )
        step_generators = None if generators is None else [g for g in generators for _ in range(n)]
        cond = global_cond.repeat_interleave(n, dim=0)
        sample = noise
        self.scheduler.set_timesteps(self.num_inference_steps)
        unet = self.policy.diffusion.unet
        for t in self.scheduler.timesteps:
            timestep = torch.full((sample.shape[0],), int(t), dtype=torch.long, device=self.device)
            output = unet(sample, timestep, global_cond=cond)
            sample = self.scheduler.step(output, t, sample, generator=step_generators).prev_sample
        return sample

    @torch.no_grad()
    def sample(
        self,
        observation: Mapping[str, torch.Tensor],
        n: int,
        generator: torch.Generator | Sequence[torch.Generator] | None = None,
    ) -> Population:
        """Sample ``n`` trajectories for each observation row; see :class:`Population`.

        ``generator`` is one generator for every row or a sequence of one per row; with
        per-row generators, row b's population depends only on its own generator.
        """
        if n < 1:
            raise ValueError(f"population size must be at least 1, got {n}")
        global_cond = self.encode(observation)
        b = global_cond.shape[0]
        normalized = self.denoise(global_cond, _row_generators(generator, b), n)
        actions = self.postprocessor(normalized).to(torch.float32)
        return Population(actions=actions.reshape(b, n, self.horizon, -1), executed=self.executed)
