"""The Jaccard's parts: cell precision / recall, point errors, the ceiling, dataset diagnosis."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from kdpe_gym.grasping.completion.diagnostics import (
    cell_scores,
    diagnose_dataset,
    jaccard_ceiling,
    label_band_ceiling,
    label_band_cloud,
    point_errors,
    sphere_frame_factor,
)
from kdpe_gym.grasping.completion.metrics import jaccard

CELL = 1 / 40


def cube_surface(side: float, count: int, seed: int) -> np.ndarray:
    mesh = trimesh.creation.box(extents=(side, side, side))
    return trimesh.sample.sample_surface(mesh, count, seed=seed)[0]


def test_cell_scores_of_a_shell_shifted_by_one_cell() -> None:
    cube = cube_surface(0.5, 20000, seed=0) + CELL / 2  # off the cell borders
    same = cell_scores(cube, cube)
    assert same["jaccard"] == same["precision"] == same["recall"] == 1.0
    shifted = cell_scores(cube + np.array([CELL, 0, 0]), cube)
    assert shifted["jaccard"] == pytest.approx(jaccard(cube + np.array([CELL, 0, 0]), cube))
    assert shifted["precision"] < 0.9 and shifted["recall"] < 0.9
    assert shifted["precision_1cell"] == shifted["recall_1cell"] == 1.0
    assert shifted["outside"] == 0.0
    assert cell_scores(cube * 2.2, cube)["outside"] > 0.5


def test_point_errors_measure_the_offset_from_the_surface() -> None:
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(-0.4, 0.4, (50000, 2)), np.zeros(50000)])
    lifted = plane[:2000] + np.array([0.0, 0.0, 0.02])
    errors = point_errors(lifted, plane)
    assert errors["median"] == pytest.approx(0.02, abs=0.002)
    assert errors["within_half_cell"] == 0.0 and errors["within_cell"] == 1.0


def test_the_ceiling_grows_with_the_output_size_and_stays_below_one() -> None:
    gt = cube_surface(0.8, 16384, seed=1)
    scores = jaccard_ceiling(gt, cube_surface(0.8, 131072, seed=2))
    assert scores["fps_of_gt_2048"] < scores["fps_of_gt_4096"] < 1.0
    assert scores["fps_of_surface_2048"] < scores["fps_of_surface_4096"]
    assert scores["fps_of_surface_4096"] < scores["fps_of_surface_16384"] < 1.0
    assert scores["random_4096"] < scores["random_16384"] < 1.0
    assert jaccard_ceiling(gt, gt)["surface_cells"] == 1.0


def test_the_label_band_is_as_thick_as_its_voxel() -> None:
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(-0.4, 0.4, (50000, 2)), np.full(50000, 0.0101)])
    for voxel in (0.005, 0.05):
        band = label_band_cloud(plane, voxel, 20000, rng)
        low = np.floor((0.0101 + 0.5) / voxel) * voxel - 0.5
        assert band[:, 2].min() >= low - 1e-9 and band[:, 2].max() <= low + voxel + 1e-9
    gt = cube_surface(0.8, 16384, seed=1)
    thin = label_band_ceiling(gt, cube_surface(0.8, 131072, seed=2), 0.005, (16384,))
    thick = label_band_ceiling(gt, cube_surface(0.8, 131072, seed=2), 0.05, (16384,))
    assert thick["band_fps_16384"] < 0.6 * thin["band_fps_16384"]


def test_sphere_frame_factor_of_a_unit_cube() -> None:
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    assert sphere_frame_factor(corners) == pytest.approx(1 / np.sqrt(3))


def test_diagnosis_finds_data_and_source_in_the_same_frame(tiny_dataset) -> None:
    records = diagnose_dataset(tiny_dataset, {}, limit=2, progress=False)
    ceiling = [r for r in records if r["method"] == "ceiling"]
    partial = [r for r in records if r["method"] == "partial"]
    assert len(ceiling) == len(partial) == 6
    # the stored ground truth is the source's own draw, and the partial view lies on it
    assert all(r["gt_redraw_error"] == 0.0 for r in ceiling)
    assert all(r["error_within_half_cell"] > 0.99 for r in partial)
    assert all(0 < r["precision"] <= 1 and 0 < r["recall"] < 1 for r in partial)
