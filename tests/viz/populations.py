"""Synthetic populations for the viz tests: two modes of reach trajectories and an outlier."""

from __future__ import annotations

import numpy as np

from kdpe_gym.geometry import matrix_to_rotation_6d
from kdpe_gym.viz import PopulationView

TOP_DOWN = np.diag([1.0, -1.0, -1.0])


def two_mode_population(n: int = 9, horizon: int = 16, seed: int = 0) -> np.ndarray:
    """(n, horizon, 10) trajectories: most end near (0.1, 0, 0.85), a few near (-0.1, 0, 0.85),
    one far outlier (the last member); the gripper closes half-way."""
    rng = np.random.default_rng(seed)
    start = np.array([0.0, 0.0, 1.0])
    ends = np.tile([0.1, 0.0, 0.85], (n, 1))
    ends[: n // 3] = [-0.1, 0.0, 0.85]
    ends[-1] = [0.0, 0.3, 1.1]
    ends += rng.normal(0, 0.005, ends.shape)
    alpha = np.linspace(0, 1, horizon)[None, :, None]
    positions = start + alpha * (ends[:, None] - start)
    rot6d = np.tile(np.asarray(matrix_to_rotation_6d(TOP_DOWN)), (n, horizon, 1))
    grip = np.where(np.arange(horizon) >= horizon // 2, 1.0, -1.0)
    grip = np.tile(grip, (n, 1))[..., None]
    return np.concatenate([positions, rot6d, grip], axis=-1)


def two_mode_view(n: int = 9, index: int = 0) -> PopulationView:
    """The population above as a decision whose executed slice is steps 1..8."""
    return PopulationView(
        actions=two_mode_population(n), executed=slice(1, 9), index=index, method="kdpe"
    )
