"""Gradient-based sampling (Algorithm 1) and the naive grid on an analytic implicit surface."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from kdpe_gym.grasping.completion.presets import SamplingConfig
from kdpe_gym.grasping.completion.sampling import gradient_sampling, grid_sampling

RADIUS = 0.3


def sphere_logits(points: torch.Tensor) -> torch.Tensor:
    """High (g ≈ 1) within about 1 cm of a sphere of radius 0.3, low elsewhere."""
    return 6.0 - 20000.0 * (points.norm(dim=-1) - RADIUS) ** 2


CONFIG = SamplingConfig(
    start_points=4000, iterations=20, lr=0.1, threshold=0.85, output_points=1000
)


def test_gradient_sampling_lands_on_the_surface_with_confidence() -> None:
    cloud = gradient_sampling(sphere_logits, CONFIG, torch.Generator().manual_seed(0))
    assert len(cloud.points) == CONFIG.output_points and cloud.kept > CONFIG.output_points
    radii = np.linalg.norm(cloud.points, axis=1)
    assert np.abs(radii - RADIUS).max() < 0.015
    assert (cloud.confidence > CONFIG.threshold).all() and (cloud.confidence <= 1).all()
    # Farthest-point sampling spreads the kept points over the whole sphere.
    assert (cloud.points[:, 2] > 0.2).any() and (cloud.points[:, 2] < -0.2).any()


def test_gradient_sampling_is_seeded() -> None:
    a = gradient_sampling(sphere_logits, CONFIG, torch.Generator().manual_seed(5))
    b = gradient_sampling(sphere_logits, CONFIG, torch.Generator().manual_seed(5))
    c = gradient_sampling(sphere_logits, CONFIG, torch.Generator().manual_seed(6))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.confidence, b.confidence)
    assert not np.array_equal(a.points, c.points)


def test_grid_sampling_finds_the_same_surface() -> None:
    cloud = grid_sampling(sphere_logits, CONFIG, resolution=64)
    assert 0 < len(cloud.points) <= CONFIG.output_points
    assert np.abs(np.linalg.norm(cloud.points, axis=1) - RADIUS).max() < 0.015


def test_nothing_above_threshold_gives_an_empty_cloud() -> None:
    cloud = gradient_sampling(
        lambda p: torch.full(p.shape[:1], -5.0) + 0 * p.sum(-1), CONFIG, torch.Generator()
    )
    assert cloud.empty and cloud.points.shape == (0, 3)


def test_points_outside_the_unit_cube_are_not_kept() -> None:
    # A sphere of radius 0.7 crosses the cube's faces: g is high on all of it, but a trained
    # model's g means nothing outside [-0.5, 0.5]³ (its queries never left it).
    def big_sphere(points: torch.Tensor) -> torch.Tensor:
        return 6.0 - 20000.0 * (points.norm(dim=-1) - 0.7) ** 2

    inside = gradient_sampling(big_sphere, CONFIG, torch.Generator().manual_seed(0))
    assert len(inside.points) > 0 and np.abs(inside.points).max() <= 0.5
    loose = replace(CONFIG, unit_cube_only=False)
    everywhere = gradient_sampling(big_sphere, loose, torch.Generator().manual_seed(0))
    assert (np.abs(everywhere.points) > 0.5).any(axis=1).mean() > 0.5
