"""kdpe-dir: KDPE over motion directions — its support, its choice where KDPE's density favours
members that barely move, invariances, batches, the registry and errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from kdpe_gym.selection import (
    SELECTORS,
    ActionLayout,
    DirectionKDPESelector,
    KDPESelector,
    density,
    displacement_diagnostic,
    make_selector,
)
from kdpe_gym.selection.selectors import direction_support

IDENTITY_6D = np.array([1.0, 0, 0, 0, 1, 0])
START = np.array([0.0, 0.1, 0.9])


def stay_or_move_population(rng: np.random.Generator) -> np.ndarray:
    """(16, 8, 10): 6 members that stay within 2 mm of the start (a pausing operator's chunk)
    and 10 that head along +x at speeds spread from 4 to 25 cm per chunk."""
    n_stay, n_move, steps = 6, 10, 8
    ends = np.concatenate(
        [
            START + rng.normal(0, 0.002, (n_stay, 3)),
            START + np.linspace(0.04, 0.25, n_move)[:, None] * np.array([1.0, 0, 0]),
        ]
    )
    ramp = np.linspace(0, 1, steps)[None, :, None]
    pop = np.zeros((n_stay + n_move, steps, 10))
    pop[:, :, :3] = START + ramp * (ends - START)[:, None, :]
    pop[:, :, 3:9] = IDENTITY_6D
    pop[:, :, 9] = -1.0
    return pop


def test_kdpe_picks_a_member_that_stays_and_kdpe_dir_one_that_moves():
    pop = stay_or_move_population(np.random.default_rng(0))
    kdpe = KDPESelector().select(pop)
    direction = DirectionKDPESelector().select(pop)
    # the tight minority at the start has the highest density of the last action
    assert kdpe.index < 6
    assert displacement_diagnostic(pop, START, kdpe.index).rank < 6
    # every mover heads the same way, so all share the top score: one of them is chosen
    assert direction.index >= 6
    assert displacement_diagnostic(pop, START, direction.index).rank >= 6
    assert direction.method == "kdpe-dir"


def test_scores_are_kdpe_densities_of_the_length_normalised_support():
    rng = np.random.default_rng(1)
    pop = stay_or_move_population(rng)
    motion = pop[:, -1, :3] - pop[:, 0, :3]
    length = np.linalg.norm(motion, axis=1, keepdims=True)
    support = pop[:, -1].copy()
    support[:, :3] = np.median(length) * motion / length
    scores = DirectionKDPESelector().select(pop).scores
    np.testing.assert_allclose(scores, density(support), rtol=1e-10)
    np.testing.assert_allclose(
        direction_support(torch.from_numpy(pop)[None], ActionLayout())[0].numpy(),
        support,
        atol=1e-15,
    )


def test_motion_length_away_from_the_median_does_not_change_the_scores():
    pop = stay_or_move_population(np.random.default_rng(2))
    before = DirectionKDPESelector().select(pop).scores
    longer = pop.copy()
    # the fastest member goes twice as far: the median length and every direction are unchanged
    longer[-1, :, :3] = START + 2 * (pop[-1, :, :3] - START)
    np.testing.assert_allclose(DirectionKDPESelector().select(longer).scores, before, rtol=1e-12)
    # while KDPE's density of that member drops
    assert KDPESelector().select(longer).scores[-1] < KDPESelector().select(pop).scores[-1]


def test_no_motion_leaves_only_rotation_and_gripper():
    rng = np.random.default_rng(3)
    pop = stay_or_move_population(rng)[:, :1].copy()  # T = 1: no motion within the chunk
    pop[:, 0, 9] = rng.uniform(-1, 1, len(pop))
    zeroed = pop[:, -1].copy()
    zeroed[:, :3] = 0.0
    scores = DirectionKDPESelector().select(pop).scores
    np.testing.assert_allclose(scores, density(zeroed), rtol=1e-10)


def test_batches_torch_and_the_registry():
    rng = np.random.default_rng(4)
    a, b = stay_or_move_population(rng), stay_or_move_population(rng)[::-1].copy()
    batch = np.stack([a, b])
    sel = make_selector("kdpe-dir")
    assert isinstance(sel, DirectionKDPESelector) and SELECTORS["kdpe-dir"] is DirectionKDPESelector
    out = sel.select(batch)
    assert out.index.tolist() == [sel.select(a).index, sel.select(b).index]
    t = sel.select(torch.from_numpy(batch))
    assert isinstance(t.index, torch.Tensor) and t.index.tolist() == out.index.tolist()
    np.testing.assert_allclose(t.scores.numpy(), out.scores, rtol=1e-12)
    two_arms = ActionLayout.multi_arm(2)
    both = np.concatenate([a, a], axis=-1)
    scores = DirectionKDPESelector(layout=two_arms).select(both).scores
    np.testing.assert_allclose(
        scores,
        density(
            np.concatenate(
                [direction_support(torch.from_numpy(a)[None], ActionLayout())[0].numpy()] * 2,
                axis=-1,
            ),
            layout=two_arms,
        ),
        rtol=1e-10,
    )


def test_errors_name_the_problem():
    pop = stay_or_move_population(np.random.default_rng(5))
    with pytest.raises(ValueError, match="at least 2"):
        DirectionKDPESelector().select(pop[:1])
    with pytest.raises(ValueError, match="action dimension 9"):
        DirectionKDPESelector().select(pop[..., :9])
