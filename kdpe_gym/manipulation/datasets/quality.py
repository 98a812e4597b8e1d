"""Quality figures of demonstrations: smoothness (jerk) and length.

Mean jerk is the mean norm of the third time derivative of the commanded position, by finite
differences at the control rate: a smooth, decisive operator has a low value; jitter,
hesitations that stop and restart, and re-grasps raise it.
"""

from __future__ import annotations

import numpy as np

from kdpe_gym.manipulation.datasets.lerobot_io import FPS


def mean_jerk(positions: np.ndarray, fps: int = FPS) -> float:
    """Mean ‖d³p/dt³‖ (m/s³) of a (T, 3) position sequence sampled at ``fps``.

    Sequences shorter than 4 samples have no third difference and give 0.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (T, 3), got {p.shape}")
    if p.shape[0] < 4:
        return 0.0
    jerk = np.diff(p, n=3, axis=0) * fps**3
    return float(np.linalg.norm(jerk, axis=1).mean())
