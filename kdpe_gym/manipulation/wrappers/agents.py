"""Benchmark builders of the diffusion selection methods (DP, KDPE, Tr-KDPE, KDPE-OOD).

The method registry (:mod:`kdpe_gym.benchmark.methods`) names these functions; each builds a
:class:`~kdpe_gym.manipulation.wrappers.policies.SelectionPolicy` from an
:class:`~kdpe_gym.contracts.agent.AgentContext` (the column's checkpoint, the run's population,
sampler and device, the repeat's selector seed). The slots of one vector env share one loaded
model: samplers are cached per process by (checkpoint, scheduler, steps, device).
"""

from __future__ import annotations

import functools

from kdpe_gym.contracts.agent import AgentContext
from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler


@functools.lru_cache(maxsize=8)
def cached_sampler(
    checkpoint: str, scheduler: str, steps: int, device: str
) -> DiffusionPopulationSampler:
    """The sampler of a checkpoint, loaded once per process."""
    return DiffusionPopulationSampler.from_pretrained(checkpoint, scheduler, steps, device)


def build_selection_policy(context: AgentContext) -> SelectionPolicy:
    """The selection policy of ``context.method`` over the column's checkpoint."""
    if not context.artifact:
        raise InputError(f"{context.method} needs a policy checkpoint (--checkpoints)")
    options = context.options
    sampler = cached_sampler(
        str(context.artifact),
        str(options.get("scheduler", "DDIM")),
        int(options.get("inference_steps", 10)),
        str(options.get("device", "cpu")),
    )
    return SelectionPolicy.from_sampler(
        sampler,
        int(options.get("population", 100)),
        method=context.method,
        seed=context.selector_seed,
        selection_seed=context.selector_seed,
    )
