"""Shape-completion metrics in the normalised frame: Jaccard on the 40³ grid, Chamfer L1/L2,
F-score.

- :func:`jaccard` is the thesis' metric (Table 6.1): both clouds farthest-point-sampled to
  16384 points (when larger), voxelised at 0.025 on the 40³ grid over [-0.5, 0.5]³, and the
  intersection over union of the occupied cells.
- :func:`chamfer_distances` follows PoinTr's conventions: ``l1`` is the mean of the two
  directed mean nearest-neighbour *distances* halved, ``l2`` the sum of the two directed mean
  *squared* distances.
- :func:`f_score` at ``threshold`` (0.01 = 1 % of the object's largest side, "F-Score@1%"):
  the harmonic mean of precision (predicted points within the threshold of the truth) and
  recall (true points within the threshold of the prediction).

Nearest neighbours come from ``scipy.spatial.cKDTree``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from kdpe_gym.grasping.completion.clouds import GRID_SIZE, _check_cloud, occupancy_grid, resample_to

JACCARD_POINTS = 16384
F_SCORE_THRESHOLD = 0.01


def _non_empty(points: np.ndarray, name: str) -> np.ndarray:
    points = _check_cloud(points, name)
    if len(points) == 0:
        raise ValueError(f"{name} is empty: a metric needs at least one point")
    return points


def _at_most(points: np.ndarray, count: int, name: str) -> np.ndarray:
    """``points`` farthest-point-sampled to ``count`` when larger (the thesis' evaluation size)."""
    points = _non_empty(points, name)
    return resample_to(points, count) if len(points) > count else points


def grid_jaccard(pred_grid: np.ndarray, gt_grid: np.ndarray) -> float:
    """Intersection over union of two boolean occupancy grids (1.0 when both are empty)."""
    pred_grid, gt_grid = np.asarray(pred_grid, bool), np.asarray(gt_grid, bool)
    if pred_grid.shape != gt_grid.shape:
        raise ValueError(f"grid shapes differ: {pred_grid.shape} vs {gt_grid.shape}")
    union = np.logical_or(pred_grid, gt_grid).sum()
    if union == 0:
        return 1.0
    return float(np.logical_and(pred_grid, gt_grid).sum() / union)


def jaccard(
    pred: np.ndarray,
    gt: np.ndarray,
    grid_size: int = GRID_SIZE,
    num_points: int = JACCARD_POINTS,
) -> float:
    """Thesis Jaccard of two normalised clouds (N, 3) on the ``grid_size``³ grid."""
    pred = _at_most(pred, num_points, "pred")
    gt = _at_most(gt, num_points, "gt")
    return grid_jaccard(occupancy_grid(pred, grid_size), occupancy_grid(gt, grid_size))


@dataclass(frozen=True)
class ChamferDistances:
    """Chamfer distances of a prediction to its truth (normalised units)."""

    l1: float
    l2: float

    def as_dict(self) -> dict[str, float]:
        """JSON-safe form."""
        return asdict(self)


def _directed_distances(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    distances, _ = cKDTree(target).query(source, k=1)
    return np.asarray(distances, dtype=np.float64)


def chamfer_distances(pred: np.ndarray, gt: np.ndarray) -> ChamferDistances:
    """PoinTr's Chamfer L1 and L2 between two clouds (N, 3) and (M, 3)."""
    pred, gt = _non_empty(pred, "pred"), _non_empty(gt, "gt")
    forward, backward = _directed_distances(pred, gt), _directed_distances(gt, pred)
    return ChamferDistances(
        l1=float((forward.mean() + backward.mean()) / 2),
        l2=float((forward**2).mean() + (backward**2).mean()),
    )


def f_score(pred: np.ndarray, gt: np.ndarray, threshold: float = F_SCORE_THRESHOLD) -> float:
    """F-score of ``pred`` against ``gt`` at distance ``threshold`` (0 when nothing matches)."""
    if threshold <= 0:
        raise ValueError(f"threshold must be > 0, got {threshold}")
    pred, gt = _non_empty(pred, "pred"), _non_empty(gt, "gt")
    precision = float((_directed_distances(pred, gt) < threshold).mean())
    recall = float((_directed_distances(gt, pred) < threshold).mean())
    if precision + recall == 0:
        return 0.0
    return 2 * precision * recall / (precision + recall)


def completion_metrics(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Every metric of this module for one normalised prediction: ``jaccard``, ``chamfer_l1``,
    ``chamfer_l2`` and ``f_score`` (JSON-safe floats)."""
    chamfer = chamfer_distances(pred, gt)
    return {
        "jaccard": jaccard(pred, gt),
        "chamfer_l1": chamfer.l1,
        "chamfer_l2": chamfer.l2,
        "f_score": f_score(pred, gt),
    }
