"""Jaccard, Chamfer and F-score against brute-force references and known shapes."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from torchmetrics.classification import BinaryJaccardIndex

from kdpe_gym.grasping.completion.clouds import occupancy_grid
from kdpe_gym.grasping.completion.metrics import (
    chamfer_distances,
    completion_metrics,
    f_score,
    grid_jaccard,
    jaccard,
)


def cube_surface(side: float, count: int, seed: int, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    mesh = trimesh.creation.box(extents=(side, side, side))
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return points + np.asarray(offset)


def brute_jaccard(a: np.ndarray, b: np.ndarray, voxel: float = 0.025) -> float:
    cells_a = {tuple(c) for c in np.clip(np.floor((a + 0.5) / voxel), 0, 39).astype(int)}
    cells_b = {tuple(c) for c in np.clip(np.floor((b + 0.5) / voxel), 0, 39).astype(int)}
    return len(cells_a & cells_b) / len(cells_a | cells_b)


def test_cube_against_itself_is_one_and_disjoint_is_zero() -> None:
    cube = cube_surface(0.4, 5000, seed=0)
    assert jaccard(cube, cube) == 1.0
    left = cube_surface(0.2, 3000, seed=1, offset=(-0.25, 0, 0))
    right = cube_surface(0.2, 3000, seed=2, offset=(0.25, 0, 0))
    assert jaccard(left, right) == 0.0


def test_jaccard_matches_brute_force_and_torchmetrics() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(-0.5, 0.5, (400, 3))
    b = np.concatenate([a[:200] + rng.normal(0, 0.01, (200, 3)), rng.uniform(-0.5, 0.5, (150, 3))])
    b = np.clip(b, -0.5, 0.4999)
    assert jaccard(a, b) == pytest.approx(brute_jaccard(a, b), abs=1e-12)
    metric = BinaryJaccardIndex()
    reference = metric(
        torch.from_numpy(occupancy_grid(a).reshape(-1)).long(),
        torch.from_numpy(occupancy_grid(b).reshape(-1)).long(),
    )
    assert grid_jaccard(occupancy_grid(a), occupancy_grid(b)) == pytest.approx(
        float(reference), abs=1e-6
    )


def test_jaccard_downsamples_large_clouds_to_16384() -> None:
    dense = cube_surface(0.6, 40000, seed=3)
    assert 0.9 < jaccard(dense, dense[::-1].copy()) <= 1.0


def test_chamfer_and_f_score_match_brute_force() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 3)) * 0.1, rng.normal(size=(70, 3)) * 0.1
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    forward, backward = d.min(1), d.min(0)
    chamfer = chamfer_distances(a, b)
    assert chamfer.l1 == pytest.approx((forward.mean() + backward.mean()) / 2)
    assert chamfer.l2 == pytest.approx((forward**2).mean() + (backward**2).mean())
    threshold = 0.05
    precision, recall = (forward < threshold).mean(), (backward < threshold).mean()
    assert f_score(a, b, threshold) == pytest.approx(2 * precision * recall / (precision + recall))
    assert chamfer_distances(a, a).l1 == 0.0
    assert f_score(a, a + 10.0) == 0.0


def test_bad_clouds_raise() -> None:
    with pytest.raises(ValueError, match="empty"):
        jaccard(np.zeros((0, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        chamfer_distances(np.full((3, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        f_score(np.zeros((3, 2)), np.zeros((3, 3)))


def test_completion_metrics_keys() -> None:
    cube = cube_surface(0.5, 2000, seed=4)
    metrics = completion_metrics(cube, cube)
    assert metrics == {"jaccard": 1.0, "chamfer_l1": 0.0, "chamfer_l2": 0.0, "f_score": 1.0}
