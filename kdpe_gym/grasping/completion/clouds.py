"""Point-cloud operations the completion models and metrics share: farthest-point sampling,
resampling to a fixed size and occupancy grids over the unit cube.

Farthest-point sampling of large clouds uses ``fpsample`` (QuickFPS, a bucketed KD-tree FPS),
always from index 0 so the result is a function of the cloud alone. The batched torch version
inside the encoder (2048 → 512 → 128 proxies) runs on the model's device.
"""

from __future__ import annotations

import fpsample
import numpy as np
import torch
from scipy.spatial import cKDTree

GRID_SIZE = 40
"""Cells per side of the thesis' evaluation and voxel-baseline grid over [-0.5, 0.5]³."""


def _check_cloud(points: np.ndarray, name: str = "points") -> np.ndarray:
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be an (N, 3) array, got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"{name} holds NaN or infinite coordinates")
    return points


def farthest_point_indices(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` farthest-point samples of ``points`` (N, 3), N ≥ count, from index 0."""
    points = _check_cloud(points)
    if count > len(points):
        raise ValueError(f"cannot farthest-point-sample {count} of {len(points)} points")
    if count == len(points):
        return np.arange(count)
    if count <= 0:
        return np.zeros(0, dtype=np.int64)
    # QuickFPS' KD-tree height: 2**h points per bucket; 7 suits 10^4–10^6 points.
    height = int(np.clip(np.log2(max(len(points), 2)) - 8, 3, 9))
    indices = fpsample.bucket_fps_kdline_sampling(
        np.ascontiguousarray(points, dtype=np.float32), count, h=height, start_idx=0
    )
    return np.asarray(indices, dtype=np.int64)


def resample_to(points: np.ndarray, count: int) -> np.ndarray:
    """Exactly ``count`` points: farthest-point samples when there are more, cyclic repeats when
    fewer (the same rule as the grasp env's observation)."""
    points = _check_cloud(points)
    if len(points) == 0:
        raise ValueError("cannot resample an empty cloud")
    if len(points) >= count:
        return points[farthest_point_indices(points, count)]
    return points[np.arange(count) % len(points)]


def voxel_indices(points: np.ndarray, grid_size: int = GRID_SIZE) -> np.ndarray:
    """Integer cells (N, 3) of normalised points in the ``grid_size``³ grid over [-0.5, 0.5]³,
    clipped to the grid (points outside the cube land in its border cells)."""
    points = _check_cloud(points)
    cells = np.floor((points.astype(np.float64) + 0.5) * grid_size).astype(np.int64)
    return np.clip(cells, 0, grid_size - 1)


def occupancy_grid(points: np.ndarray, grid_size: int = GRID_SIZE) -> np.ndarray:
    """Boolean ``grid_size``³ grid, True where a cell holds at least one normalised point."""
    grid = np.zeros((grid_size,) * 3, dtype=bool)
    cells = voxel_indices(points, grid_size)
    grid[cells[:, 0], cells[:, 1], cells[:, 2]] = True
    return grid


def grid_centers(grid_size: int = GRID_SIZE) -> np.ndarray:
    """The normalised centres (grid_size³, 3) of every cell, in C order of the grid."""
    axis = (np.arange(grid_size, dtype=np.float64) + 0.5) / grid_size - 0.5
    mesh = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    return mesh.reshape(-1, 3).astype(np.float32)


def torch_farthest_point_indices(points: torch.Tensor, count: int) -> torch.Tensor:
    """Batched farthest-point sampling: (B, N, 3) → (B, count) indices, each starting at 0.

    CPU tensors go through ``fpsample`` (QuickFPS, ~20× faster than the loop here); other
    devices run the exact iterative algorithm on the device.
    """
    batch, n, _ = points.shape
    if count > n:
        raise ValueError(f"cannot farthest-point-sample {count} of {n} points")
    if points.device.type == "cpu":
        cloud = points.detach().numpy()
        return torch.from_numpy(np.stack([farthest_point_indices(c, count) for c in cloud]))
    chosen = torch.zeros(batch, count, dtype=torch.long, device=points.device)
    nearest = torch.full((batch, n), float("inf"), device=points.device, dtype=points.dtype)
    last = torch.zeros(batch, dtype=torch.long, device=points.device)
    rows = torch.arange(batch, device=points.device)
    with torch.no_grad():
        for i in range(1, count):
            anchor = points[rows, last].unsqueeze(1)
            nearest = torch.minimum(nearest, ((points - anchor) ** 2).sum(-1))
            last = nearest.argmax(dim=1)
            chosen[:, i] = last
    return chosen


def gather_points(values: torch.Tensor, indices: torch.Tensor) -> torch.Tensor:
    """``values`` (B, N, C) at ``indices`` (B, M) or (B, M, K) → (B, M, C) or (B, M, K, C)."""
    batch = values.shape[0]
    flat = indices.reshape(batch, -1)
    picked = torch.gather(values, 1, flat.unsqueeze(-1).expand(-1, -1, values.shape[-1]))
    return picked.reshape(*indices.shape, values.shape[-1])


def knn_indices(queries: torch.Tensor, points: torch.Tensor, k: int) -> torch.Tensor:
    """Indices (B, M, k) of the ``k`` nearest ``points`` (B, N, 3) to each query (B, M, 3).

    On CPU a ``scipy.spatial.cKDTree`` per cloud (5× faster than a dense distance matrix at
    2048 points); elsewhere ``torch.cdist`` and ``topk`` on the device.
    """
    if queries.device.type == "cpu":
        found = [
            cKDTree(p.detach().numpy()).query(q.detach().numpy(), k=k)[1].reshape(len(q), k)
            for q, p in zip(queries, points, strict=True)
        ]
        return torch.from_numpy(np.stack(found).astype(np.int64))
    distances = torch.cdist(queries, points)
    return distances.topk(k, dim=-1, largest=False).indices
