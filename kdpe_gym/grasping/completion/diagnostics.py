"""Why a completion scores the Jaccard it does: cell precision / recall and per-point errors.

:func:`~kdpe_gym.grasping.completion.metrics.jaccard` is one number; these split it into its parts
on the
same grid and with the same resampling, so a low score can be read:

- :func:`cell_scores`: the occupied cells of prediction and truth as precision (predicted cells
  that are true cells), recall (true cells that are predicted), their Jaccard, and the same
  precision and recall *within one cell* (a predicted cell counts when one of its 26 neighbours
  or itself is a true cell): a shell offset or thickened by one cell has a low precision but a
  high one-cell precision; a completion that misses the unseen side has a low recall either
  way. Also the fraction of predicted points outside the unit cube (the grid clips them into
  its border cells).
- :func:`point_errors`: distances of predicted points to a dense sample of the true surface
  (median, 90th percentile, fraction within half a cell and within one cell).
- :func:`jaccard_ceiling`: the Jaccard a *perfect* completion reaches — points drawn on the
  true surface itself — for a given output size, i.e. what the metric can give at all.
- :func:`label_band_ceiling`: the same for a model that learned the training labels exactly
  (g = 1 in every 5 mm label voxel that holds surface), sampled uniformly in that band.
- :func:`diagnose_dataset`: all three for the partial cloud and each completer on the first
  shapes of a completion dataset, against a fresh dense draw of each shape's true surface from
  the dataset's own source (``benchmarks/completion.py --diagnose`` prints the tables).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.clouds import GRID_SIZE, occupancy_grid, resample_to
from kdpe_gym.grasping.completion.completers import Completer
from kdpe_gym.grasping.completion.data import CompletionDataset
from kdpe_gym.grasping.completion.metrics import JACCARD_POINTS, _at_most, grid_jaccard, jaccard
from kdpe_gym.grasping.completion.sources import SPLITS, PrimitiveSource, ShapeSource

_NEIGHBOURS = np.ones((3, 3, 3), dtype=bool)


def cell_scores(
    pred: np.ndarray,
    gt: np.ndarray,
    grid_size: int = GRID_SIZE,
    num_points: int = JACCARD_POINTS,
) -> dict[str, float]:
    """Cell precision, recall and Jaccard of two normalised clouds (as :func:`jaccard` grids
    them), the one-cell-tolerant precision and recall, cell counts and the fraction of
    predicted points outside [-0.5, 0.5]³."""
    pred = _at_most(pred, num_points, "pred")
    gt = _at_most(gt, num_points, "gt")
    pred_grid, gt_grid = occupancy_grid(pred, grid_size), occupancy_grid(gt, grid_size)
    hits = np.logical_and(pred_grid, gt_grid).sum()
    near_gt = ndimage.binary_dilation(gt_grid, structure=_NEIGHBOURS)
    near_pred = ndimage.binary_dilation(pred_grid, structure=_NEIGHBOURS)
    pred_cells, gt_cells = int(pred_grid.sum()), int(gt_grid.sum())
    return {
        "jaccard": grid_jaccard(pred_grid, gt_grid),
        "precision": float(hits / pred_cells),
        "recall": float(hits / gt_cells),
        "precision_1cell": float(np.logical_and(pred_grid, near_gt).sum() / pred_cells),
        "recall_1cell": float(np.logical_and(gt_grid, near_pred).sum() / gt_cells),
        "pred_cells": float(pred_cells),
        "gt_cells": float(gt_cells),
        "outside": float((np.abs(pred) > 0.5).any(axis=1).mean()),
    }


def point_errors(
    pred: np.ndarray, surface: np.ndarray, cell: float = 1.0 / GRID_SIZE
) -> dict[str, float]:
    """Distances of ``pred`` (N, 3) to the nearest of ``surface`` (M, 3), a dense sample of the
    true surface (normalised units): median, 90th percentile, fraction within ``cell / 2`` and
    within ``cell``."""
    distances, _ = cKDTree(surface).query(np.asarray(pred, dtype=np.float64), k=1)
    return {
        "median": float(np.median(distances)),
        "p90": float(np.percentile(distances, 90)),
        "within_half_cell": float((distances <= cell / 2).mean()),
        "within_cell": float((distances <= cell).mean()),
    }


def jaccard_ceiling(
    gt: np.ndarray,
    surface: np.ndarray,
    sizes: tuple[int, ...] = (2048, 4096, 16384),
    grid_size: int = GRID_SIZE,
) -> dict[str, float]:
    """Jaccard against ``gt`` of perfect completions of each output size in ``sizes``.

    ``surface`` is an independent dense sample of the same true surface (more points than
    any size). Keys: ``fps_of_gt_<n>`` (``gt`` itself farthest-point-sampled to n: every cell
    is a true cell, only coverage is lost), ``fps_of_surface_<n>`` (the dense sample
    farthest-point-sampled to n: the thesis' sampler on a perfect implicit surface),
    ``random_<n>`` (n random points of the dense sample: n uniform surface points) and
    ``surface_cells`` (the whole dense sample: every cell the true surface crosses, what a
    perfect 40³ surface-occupancy model would output).
    """
    scores: dict[str, float] = {}
    order = np.random.default_rng(0).permutation(len(surface))  # a sampler may group by part
    for n in sizes:
        if n < len(gt):
            scores[f"fps_of_gt_{n}"] = jaccard(resample_to(gt, n), gt, grid_size)
        scores[f"fps_of_surface_{n}"] = jaccard(resample_to(surface, n), gt, grid_size)
        scores[f"random_{n}"] = jaccard(surface[order[:n]], gt, grid_size)
    scores["surface_cells"] = jaccard(surface, gt, grid_size, num_points=len(surface))
    return scores


def label_band_cloud(
    surface: np.ndarray, voxel: float, count: int, rng: np.random.Generator
) -> np.ndarray:
    """``count`` points uniform in the cells of side ``voxel`` (grid anchored at -0.5, as
    :func:`~kdpe_gym.grasping.completion.training.near_surface_labels`) that hold ``surface``
    points,
    clipped to the unit cube as the training queries are: the region a model that learned the
    near-surface labels perfectly marks g = 1, and so where Algorithm 1 puts its points."""
    cells = np.unique(np.floor((np.asarray(surface) + 0.5) / voxel).astype(np.int64), axis=0)
    picks = cells[rng.integers(len(cells), size=count)]
    return np.clip((picks + rng.random((count, 3))) * voxel - 0.5, -0.5, 0.5)


def label_band_ceiling(
    gt: np.ndarray,
    surface: np.ndarray,
    voxel: float,
    sizes: tuple[int, ...] = (4096, 16384),
    seed: int = 0,
    prefix: str = "band",
) -> dict[str, float]:
    """Jaccard against ``gt`` of a perfect model of the training labels (label voxel of side
    ``voxel``, normalised units), sampled as :func:`label_band_cloud` and farthest-point-sampled
    to each size: ``<prefix>_fps_<n>``."""
    band = label_band_cloud(surface, voxel, 8 * max(sizes), np.random.default_rng(seed))
    return {f"{prefix}_fps_{n}": jaccard(resample_to(band, n), gt) for n in sizes}


def sphere_frame_factor(gt: np.ndarray) -> float:
    """The factor from this package's normalised frame (largest box side 1) to the reference
    code's (andrearosasco/pcr ``GraspingDataset``: the same centre, scale = twice the largest
    distance of a ground-truth point from it), where the object fills less of the 40³ grid."""
    return float(1.0 / (2.0 * np.linalg.norm(np.asarray(gt, dtype=np.float64), axis=1).max()))


REFERENCE_LABEL_VOXEL = 0.005
"""The reference code's label voxel (andrearosasco/pcr: ``tolerance = 0.005`` for the grasping
data, ``check_occupancy`` on a 200³ grid of the unit cube): normalised units, not metres."""

SURFACE_SEED_OFFSET = 7_000_003
"""Added to a sample's env seed to draw the independent dense surface (never a dataset seed)."""


def source_from_manifest(manifest: dict[str, Any]) -> ShapeSource:
    """The shape source a dataset's manifest describes (``grasp-env`` or ``primitives``)."""
    description = dict(manifest["source"])
    kind = description.pop("source")
    if kind == "primitives":
        return PrimitiveSource(**description)
    if kind == "grasp-env":
        from kdpe_gym.grasping.completion.grasp_source import GraspEnvSource

        description.pop("fingerprint", None)
        return GraspEnvSource(**description)
    raise InputError(f"unknown shape source {kind!r} in the dataset's manifest")


def diagnose_dataset(
    data: str | Path,
    completers: dict[str, Completer],
    splits: tuple[str, ...] = SPLITS,
    limit: int | None = 30,
    surface_points: int = 131072,
    label_voxel: float = 0.005,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Per shape of each split (the first ``limit``), against a fresh ``surface_points`` draw
    of its true surface from the dataset's own source:

    - one ``ceiling`` record: :func:`jaccard_ceiling`, :func:`label_band_ceiling` for the
      training label's voxel (``label_voxel`` metres; ``label_voxel_cells``: its side in 40³
      cells), the same for the reference code's label voxel (``ref_band_fps_16384``), the
      perfect 16384-point completion in the reference code's frame
      (``fps_of_surface_16384_sphere_frame``, :func:`sphere_frame_factor`) and
      ``gt_redraw_error``, the largest coordinate difference between the stored
      ground truth and the source's redraw of it with the sample's seed (0 when data and source
      agree on the shape and its frame);
    - one ``partial`` record and one per completer (ground-truth frame, seed = the index, as
      ``eval-completion``), with :func:`cell_scores`, ``error_*`` (:func:`point_errors`) and
      ``jaccard_sphere_frame`` (the Jaccard in the reference code's frame).
    """
    from tqdm import tqdm

    records: list[dict[str, Any]] = []
    for split in splits:
        dataset = CompletionDataset(data, splits=(split,))
        source = source_from_manifest(dataset.manifest)
        count = len(dataset) if limit is None else min(limit, len(dataset))
        for index in tqdm(range(count), desc=f"diagnose {split}", disable=not progress):
            item, frame = dataset[index], dataset.frame(index)
            seed, gt = int(item["seed"]), item["complete"]
            surface = frame.to_normalised(
                source.surface(split, seed, surface_points, seed + SURFACE_SEED_OFFSET)
            )
            redraw = frame.to_normalised(source.surface(split, seed, len(gt), seed))
            base = {"split": split, "index": index, "seed": seed, "family": item["family"]}
            voxel = label_voxel / float(item["frame_scale"])
            factor = sphere_frame_factor(gt)
            perfect = resample_to(surface, JACCARD_POINTS)
            records.append(
                {
                    **base,
                    "method": "ceiling",
                    "gt_redraw_error": float(np.abs(redraw - gt).max()),
                    "label_voxel_cells": voxel * GRID_SIZE,
                    **jaccard_ceiling(gt, surface),
                    **label_band_ceiling(gt, surface, voxel, seed=index),
                    **label_band_ceiling(
                        gt, surface, REFERENCE_LABEL_VOXEL, (16384,), index, "ref_band"
                    ),
                    "fps_of_surface_16384_sphere_frame": jaccard(perfect * factor, gt * factor),
                }
            )
            clouds = {"partial": item["partial"]}
            for name, completer in completers.items():
                completion = completer.complete(frame.to_world(item["partial"]), index, frame)
                clouds[name] = completion.normalised
            for name, cloud in clouds.items():
                record = {**base, "method": name, "points": len(cloud)}
                if len(cloud):
                    errors = point_errors(cloud, surface)
                    record |= cell_scores(cloud, gt) | {f"error_{k}": v for k, v in errors.items()}
                    record["jaccard_sphere_frame"] = jaccard(cloud * factor, gt * factor)
                records.append(record)
    return records
