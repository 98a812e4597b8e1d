"""Synthetic populations of 10-D actions (pos | rot6d | gripper) for the selection tests."""

import numpy as np
from scipy.spatial.transform import Rotation


def actions_around(rng, n, center_pos, center_rotvec, grip, pos_std=0.01, rot_std=0.05):
    """``n`` actions scattered around one pose: a mode of the population."""
    pos = np.asarray(center_pos) + rng.normal(0, pos_std, (n, 3))
    base = Rotation.from_rotvec(center_rotvec)
    rot = Rotation.from_rotvec(rng.normal(0, rot_std, (n, 3))) * base
    rot6d = rot.as_matrix()[:, :2, :].reshape(n, 6)
    g = np.full((n, 1), grip) + rng.normal(0, 0.05, (n, 1))
    return np.concatenate([pos, rot6d, g], axis=1)


def multimodal(rng, sizes=(30, 12), n_outliers=3):
    """Two modes of different size plus widely scattered outliers (last ``n_outliers`` rows)."""
    major = actions_around(rng, sizes[0], [0.1, 0.0, 0.9], [np.pi, 0, 0], -1.0)
    minor = actions_around(rng, sizes[1], [-0.1, 0.2, 1.0], [np.pi, 0, 0.8], 1.0)
    outliers = np.concatenate(
        [
            rng.uniform(-0.5, 0.5, (n_outliers, 3)) + np.array([0, 0, 1.0]),
            Rotation.random(n_outliers, random_state=int(rng.integers(1 << 31)))
            .as_matrix()[:, :2, :]
            .reshape(n_outliers, 6),
            rng.uniform(-1, 1, (n_outliers, 1)),
        ],
        axis=1,
    )
    return np.concatenate([major, minor, outliers])
