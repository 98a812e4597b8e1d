"""Population sampling from a LeRobot diffusion checkpoint: shapes, seeding, schedulers."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from kdpe_gym.manipulation.wrappers.sampler import (
    DiffusionPopulationSampler,
    PopulationSampler,
    decision_generator,
)


def _observation(batch: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "observation.state": torch.rand(batch, 2, 9, generator=g),
        "observation.environment_state": torch.rand(batch, 2, 10, generator=g),
    }


@pytest.fixture(scope="module")
def sampler(tiny_checkpoint) -> DiffusionPopulationSampler:
    return DiffusionPopulationSampler.from_pretrained(tiny_checkpoint, "DDIM", 10)


def test_population_shape_and_executed_slice(sampler):
    assert isinstance(sampler, PopulationSampler)
    population = sampler.sample(_observation(3), 7, decision_generator(0, 0))
    assert population.actions.shape == (3, 7, 16, 10)
    assert population.executed == slice(1, 9)
    assert population.executed_actions.shape == (3, 7, 8, 10)
    assert torch.isfinite(population.actions).all()


@pytest.mark.parametrize("scheduler", ["DDIM", "DDPM"])
def test_same_generator_seed_gives_same_population(tiny_checkpoint, scheduler):
    s = DiffusionPopulationSampler.from_pretrained(tiny_checkpoint, scheduler, 5)
    obs = _observation(2)
    a = s.sample(obs, 6, [decision_generator(3, 1), decision_generator(4, 1)]).actions
    b = s.sample(obs, 6, [decision_generator(3, 1), decision_generator(4, 1)]).actions
    c = s.sample(obs, 6, [decision_generator(3, 2), decision_generator(4, 2)]).actions
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)


def test_row_population_does_not_depend_on_batch_neighbours(sampler):
    obs = _observation(3)
    gens = [decision_generator(s, 0) for s in (10, 11, 12)]
    batched = sampler.sample(obs, 5, gens).actions
    alone = sampler.sample({k: v[1:2] for k, v in obs.items()}, 5, [decision_generator(11, 0)])
    np.testing.assert_allclose(alone.actions[0].numpy(), batched[1].numpy(), atol=1e-4)


def test_population_members_differ_and_are_unnormalized(sampler, tiny_checkpoint):
    population = sampler.sample(_observation(1), 8, decision_generator(0, 0)).actions[0]
    assert population.std(dim=0).mean() > 0
    # Actions come back in the data's units: positions near the synthetic demos (z ~ 0.8-1.0),
    # not in the normalized [-1, 1] range of every dimension.
    stats_max = sampler.postprocessor.steps[0]._tensor_stats["action"]["max"]
    stats_min = sampler.postprocessor.steps[0]._tensor_stats["action"]["min"]
    assert (population <= stats_max + 1e-4).all() and (population >= stats_min - 1e-4).all()


def test_decision_generator_is_deterministic_and_distinct():
    a = torch.randn(4, generator=decision_generator(1, 2))
    b = torch.randn(4, generator=decision_generator(1, 2))
    c = torch.randn(4, generator=decision_generator(2, 1))
    assert torch.equal(a, b) and not torch.equal(a, c)
    with pytest.raises(ValueError, match="non-negative"):
        decision_generator(-1, 0)


def test_bad_inputs_raise_clear_errors(sampler, tiny_checkpoint, tmp_path):
    with pytest.raises(KeyError, match=r"observation\.environment_state"):
        sampler.sample({"observation.state": torch.zeros(1, 2, 9)}, 2)
    with pytest.raises(ValueError, match="shape"):
        sampler.sample(
            {
                "observation.state": torch.zeros(1, 9),
                "observation.environment_state": torch.zeros(1, 10),
            },
            2,
        )
    with pytest.raises(ValueError, match=r"one torch\.Generator per batch row"):
        sampler.sample(_observation(2), 2, [decision_generator(0, 0)])
    with pytest.raises(ValueError, match="noise_scheduler"):
        DiffusionPopulationSampler.from_pretrained(tiny_checkpoint, "Euler", 5)
    with pytest.raises(FileNotFoundError, match=r"config\.json"):
        DiffusionPopulationSampler.from_pretrained(tmp_path, "DDIM", 5)
