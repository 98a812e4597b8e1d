"""Re-scoring a population: the viewer's scores are the selectors' own."""

from __future__ import annotations

import numpy as np
import pytest

from kdpe_gym.errors import InputError
from kdpe_gym.selection import Bandwidths, KDPESelector, TrKDPESelector, density
from kdpe_gym.viz import PopulationView, bandwidth_grid, score_population, trajectory_poses
from kdpe_gym.viz.population import bandwidth_label, population_spread
from tests.viz.populations import TOP_DOWN, two_mode_view


def test_scores_are_the_selectors_scores():
    view = two_mode_view(n=9)
    executed = view.executed_actions
    kdpe = score_population(view, "kdpe")
    np.testing.assert_allclose(np.exp(kdpe), density(executed[:, -1]), rtol=1e-12)
    assert int(np.argmax(kdpe)) == KDPESelector().select(executed).index
    tr = score_population(view, "tr-kdpe")
    np.testing.assert_allclose(tr, TrKDPESelector().select(executed).scores, rtol=1e-12)
    assert score_population(view, "none") is None
    with pytest.raises(InputError, match="unknown score"):
        score_population(view, "density")


def test_a_wide_bandwidth_merges_the_modes():
    view = two_mode_view(n=9)
    narrow = score_population(view, "kdpe", Bandwidths(pos=0.01))
    wide = score_population(view, "kdpe", Bandwidths(pos=1.0))
    # narrow: the big mode (members 3..7) is denser than the small one; wide: nearly flat
    assert narrow[3:8].min() > narrow[:3].max()
    assert np.ptp(wide) < 0.1 * np.ptp(narrow)


def test_bandwidth_grid_is_the_product_of_the_given_values():
    grid = bandwidth_grid(pos=[0.02, 0.05], rot=[0.1, 0.5])
    assert len(grid) == 4
    assert {b.grip for b in grid} == {Bandwidths().grip}
    assert bandwidth_label(grid[0]) == "pos0.02_rot0.1_grip1"


def test_poses_and_spread():
    view = two_mode_view(n=4)
    (poses,) = trajectory_poses(view.actions, view.layout)
    assert poses.positions.shape == (4, 16, 3)
    np.testing.assert_allclose(poses.rotations[0, 0], TOP_DOWN, atol=1e-12)
    last = view.executed_actions[:, -1, :3]
    assert population_spread(view) == pytest.approx(np.linalg.norm(last.std(axis=0)))


def test_bad_views_are_refused():
    with pytest.raises(InputError, match=r"shape \(N, H, D\)"):
        PopulationView(actions=np.zeros((3, 10)), executed=slice(0, 2), index=0, method="dp")
    with pytest.raises(InputError, match="outside a population of 3"):
        PopulationView(actions=np.zeros((3, 4, 10)), executed=slice(0, 2), index=3, method="dp")
