"""The GPD-style planner: antipodal grasps across the expected faces of a box and a cylinder,
the table plane, the closing-region indices, determinism, and bad clouds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from kdpe_gym.grasping import PlannerConfig, PlannerInputError, plan_grasps, voxelize
from kdpe_gym.grasping.objects import ModelInfo, ObjectModel, _finish, _frustum, box_model
from kdpe_gym.grasping.planner import rank_tier

TABLE = 0.8
COS20 = np.cos(np.radians(20))
FAST = PlannerConfig(num_samples=60)
"""Fewer samples than the default 200 keep the tests quick; the search is the same."""


def _on_table(model: ObjectModel, n: int = 4096, seed: int = 0) -> np.ndarray:
    pts = model.sample_surface(n, seed=seed)
    return pts + np.array([0.0, 0.0, TABLE - pts[:, 2].min()])


@pytest.fixture(scope="module")
def box_cloud() -> np.ndarray:
    return _on_table(box_model((0.05, 0.08, 0.12)))


@pytest.fixture(scope="module")
def cylinder_cloud() -> np.ndarray:
    info = ModelInfo(0, "cyl", "cylinder", 0)
    cyl = _finish(info, [_frustum(0.025, 0.025, -0.05, 0.05, 48)], 500.0)
    return _on_table(cyl)


def test_box_top_candidates_are_antipodal_across_its_side_faces(box_cloud) -> None:
    cands = plan_grasps(box_cloud, table_height=TABLE, config=FAST)
    assert len(cands) >= 10
    keys = [(rank_tier(c.depth, FAST), -c.score) for c in cands]
    assert keys == sorted(keys)
    extents = np.array([0.05, 0.08, 0.12])
    for c in cands[:5]:
        assert c.antipodal == 2 and min(c.num_viable) >= 6
        axis = np.abs(c.closing_axis)
        k = int(np.argmax(axis))
        assert axis[k] > COS20 and k in (0, 1), "closes across the 5 or 8 cm faces, never 12"
        assert extents[k] < c.width <= 0.085
        assert np.linalg.det(c.rotation) == pytest.approx(1.0)
        assert np.allclose(c.rotation.T @ c.rotation, np.eye(3), atol=1e-9)
        # the hand stays above the table: its centre is above the pads' half height
        assert c.centre[2] > TABLE


def test_cylinder_top_candidates_close_across_its_axis(cylinder_cloud) -> None:
    cands = plan_grasps(cylinder_cloud, table_height=TABLE, config=FAST)
    assert cands
    for c in cands[:5]:
        assert c.antipodal == 2
        assert abs(c.closing_axis[2]) < np.sin(np.radians(20))  # perpendicular to the axis
        radial = np.linalg.norm(c.centre[:2])
        assert radial < 0.012  # centred on the axis
        assert 0.05 < c.width <= 0.085


def test_partial_box_cloud_from_a_camera(box_cloud) -> None:
    camera = np.array([0.0, -0.35, TABLE + 0.4])
    facing = box_cloud[(box_cloud[:, 1] < 0.0399) | (box_cloud[:, 2] > TABLE + 0.1199)]
    cands = plan_grasps(facing, viewpoint=camera, table_height=TABLE, config=FAST)
    assert cands and cands[0].approach @ (facing.mean(0) - camera) > 0


def test_table_plane_rejects_hands_below_it(box_cloud) -> None:
    for c in plan_grasps(box_cloud, table_height=TABLE, config=FAST)[:20]:
        assert c.approach[2] < 0.5  # nothing approaches from below the table
    no_table = plan_grasps(box_cloud, table_height=None, config=FAST)
    assert any(c.approach[2] > 0.5 for c in no_table), "without a table, from below is fine"


def test_closing_indices_point_into_the_input_cloud(box_cloud) -> None:
    cloud = box_cloud.copy()
    cloud[::97] = np.nan
    cands = plan_grasps(cloud, table_height=TABLE, config=FAST)
    c = cands[0]
    idx = c.closing_indices
    assert len(idx) > 20 and np.all(np.isfinite(cloud[idx]))
    local = (cloud[idx] - c.centre) @ c.rotation
    assert np.all(np.abs(local[:, 1]) < c.width / 2)
    assert np.all(np.abs(local[:, 2]) < 0.011 + 1e-9)
    action = c.action()
    assert action.shape == (10,) and action.dtype == np.float32
    assert np.allclose(action[3:6], c.rotation[0]) and np.allclose(action[6:9], c.rotation[1])
    assert np.allclose(c.pose[:3, 3], c.centre)


def test_deterministic_in_the_seed(box_cloud) -> None:
    a = plan_grasps(box_cloud, table_height=TABLE, seed=3, config=FAST)
    b = plan_grasps(box_cloud, table_height=TABLE, seed=3, config=FAST)
    assert [c.score for c in a] == [c.score for c in b]
    assert all(np.array_equal(x.centre, y.centre) for x, y in zip(a, b, strict=True))


def test_voxel_grid_averages_points() -> None:
    pts = np.array([[0.0005, 0, 0], [0.0015, 0, 0], [0.0045, 0, 0]])
    vox, inverse = voxelize(pts, 0.003)
    assert np.allclose(vox, [[0.001, 0, 0], [0.0045, 0, 0]])
    assert inverse.tolist() == [0, 0, 1]


@pytest.mark.parametrize(
    "cloud",
    [
        np.zeros((0, 3)),
        np.full((500, 3), np.nan),
        np.random.default_rng(0).normal(size=(10, 3)) * 0.01,
        np.zeros((2048, 3)),  # a zero-padded cloud with nothing seen
    ],
)
def test_bad_clouds_give_no_candidates(cloud) -> None:
    assert plan_grasps(cloud, table_height=TABLE, config=FAST) == []


def test_a_cloud_of_the_wrong_shape_is_an_error() -> None:
    with pytest.raises(PlannerInputError, match=r"\(N, 3\)"):
        plan_grasps(np.zeros((100, 2)))
    with pytest.raises(ValueError):
        plan_grasps(np.zeros(30))


def test_config_changes_the_search(box_cloud) -> None:
    few = plan_grasps(box_cloud, table_height=TABLE, config=PlannerConfig(num_samples=10))
    assert 0 < len(few) <= 10 * 8 * 2


def test_deep_candidates_rank_before_shallow_ones_and_the_rest_by_score(box_cloud) -> None:
    """Candidates whose fingertips reach ``min_depth`` come first, each tier by score; with
    ``min_depth=0`` the ranking is by score alone. A low box gets plans from the shallow tier."""
    cfg = PlannerConfig(num_samples=60, max_candidates=10_000)
    ranked = plan_grasps(box_cloud, table_height=TABLE, config=cfg)
    tiers = [rank_tier(c.depth, cfg) for c in ranked]
    assert tiers == sorted(tiers) and 0 in tiers and 1 in tiers
    for tier in (0, 1):
        scores = [c.score for c, t in zip(ranked, tiers, strict=True) if t == tier]
        assert scores == sorted(scores, reverse=True)
    by_score = plan_grasps(box_cloud, table_height=TABLE, config=replace(cfg, min_depth=0.0))
    assert [c.score for c in by_score] == sorted((c.score for c in ranked), reverse=True)
    assert rank_tier(0.5, cfg) == 0 and rank_tier(0.49, cfg) == 1
    low = _on_table(box_model((0.05, 0.08, 0.025)))
    low_plans = plan_grasps(low, table_height=TABLE, config=cfg)
    assert low_plans and all(rank_tier(c.depth, cfg) == 1 for c in low_plans)
