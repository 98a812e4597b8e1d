"""Drawing a complete cloud with per-point confidence from an implicit surface g(p) ∈ [0, 1].

- :func:`gradient_sampling` is the thesis' Algorithm 1: start from N(0, I) points, take Adam
  steps (lr 0.1) on BCE(g(x), 1) — each point climbs toward the surface — for 20 iterations;
  at every iteration (and after the last step) keep the points with g(x) > τ together with
  their confidence — only those inside the unit cube, where g was trained, unless
  ``config.unit_cube_only`` is off; farthest-point-sample the kept set to the output size.
- :func:`grid_sampling` is the naive alternative: evaluate g on a dense grid over the unit cube
  and keep the cells above τ (then the same farthest-point sampling).

Both take the implicit function as a callable from normalised points (Q, 3) to logits (Q,), so
they work with any implicit model; the start points come from a seeded ``torch.Generator``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from kdpe_gym.grasping.completion.clouds import farthest_point_indices
from kdpe_gym.grasping.completion.presets import SamplingConfig

ImplicitLogits = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class SampledCloud:
    """Points (K, 3) in the normalised frame with their confidence g(p) (K,), K ≤ the output
    size (fewer when fewer points cleared τ; zero when none did)."""

    points: np.ndarray
    confidence: np.ndarray
    kept: int

    @property
    def empty(self) -> bool:
        """Whether no point cleared the threshold."""
        return len(self.points) == 0


def _finish(
    points: list[torch.Tensor], confidence: list[torch.Tensor], output_points: int
) -> SampledCloud:
    if not points:
        return SampledCloud(np.zeros((0, 3), np.float32), np.zeros(0, np.float32), 0)
    cloud = torch.cat(points).numpy().astype(np.float32)
    scores = torch.cat(confidence).numpy().astype(np.float32)
    if len(cloud) > output_points:
        chosen = farthest_point_indices(cloud, output_points)
        return SampledCloud(cloud[chosen], scores[chosen], len(cloud))
    return SampledCloud(cloud, scores, len(cloud))


def gradient_sampling(
    logits: ImplicitLogits, config: SamplingConfig, generator: torch.Generator
) -> SampledCloud:
    """Thesis Algorithm 1 over ``logits`` (see the module docstring)."""
    x = torch.randn(config.start_points, 3, generator=generator).requires_grad_(True)
    optimizer = torch.optim.Adam([x], lr=config.lr)
    kept_points, kept_confidence = [], []
    target = torch.ones(config.start_points)
    for iteration in range(config.iterations + 1):
        values = logits(x)
        confidence = torch.sigmoid(values.detach())
        keep = confidence > config.threshold
        if config.unit_cube_only:
            keep &= (x.detach().abs() <= 0.5).all(dim=1)
        if keep.any():
            kept_points.append(x.detach()[keep].clone())
            kept_confidence.append(confidence[keep])
        if iteration == config.iterations:
            break
        loss = torch.nn.functional.binary_cross_entropy_with_logits(values, target, reduction="sum")
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return _finish(kept_points, kept_confidence, config.output_points)


def grid_sampling(
    logits: ImplicitLogits, config: SamplingConfig, resolution: int = 64, chunk: int = 65536
) -> SampledCloud:
    """The naive sampler: g on a ``resolution``³ grid of cell centres over the unit cube."""
    axis = (torch.arange(resolution, dtype=torch.float32) + 0.5) / resolution - 0.5
    grid = torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"), dim=-1).reshape(-1, 3)
    kept_points, kept_confidence = [], []
    with torch.no_grad():
        for start in range(0, len(grid), chunk):
            points = grid[start : start + chunk]
            confidence = torch.sigmoid(logits(points))
            keep = confidence > config.threshold
            kept_points.append(points[keep])
            kept_confidence.append(confidence[keep])
    kept_points = [p for p in kept_points if len(p)]
    kept_confidence = [c for c in kept_confidence if len(c)]
    return _finish(kept_points, kept_confidence, config.output_points)
