"""Small, real-format LeRobot datasets for training tests (written with the dataset writer)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kdpe_gym.manipulation.datasets.lerobot_io import Episode, EpisodeInfo, write_dataset

TOP_DOWN_ROT6D = np.array([1.0, 0.0, 0.0, 0.0, -1.0, 0.0])
"""First two rows of diag(1, -1, -1): a gripper pointing down."""


def synthetic_episode(seed: int, length: int, profile: str, cameras: tuple[str, ...] = ()):
    """A reach-and-grasp-like demonstration: the end effector moves to an object and closes."""
    rng = np.random.default_rng(seed)
    target = np.array([0.0, 0.0, 0.82]) + rng.uniform(-0.05, 0.05, 3) * [1, 1, 0]
    start = np.array([-0.1, 0.0, 1.0]) + rng.normal(0, 0.01, 3)
    alpha = np.clip(np.linspace(0, 1.3, length), 0, 1)[:, None]
    pos = start + alpha * (target - start)
    grip = np.where(alpha[:, 0] >= 1, 1.0, -1.0)
    action = np.concatenate(
        [pos, np.tile(TOP_DOWN_ROT6D, (length, 1)), grip[:, None]], axis=1
    ).astype(np.float32)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (length, 1)) + rng.normal(0, 1e-3, (length, 4))
    gripper_qpos = np.stack([0.04 - 0.03 * (grip > 0), -0.04 + 0.03 * (grip > 0)], axis=1)
    state = np.concatenate([pos, quat, gripper_qpos], axis=1).astype(np.float32)
    obj = np.concatenate([target, [0, 0, 0, 1], target - pos[0]])
    env_state = np.tile(obj, (length, 1)).astype(np.float32)
    images = {cam: rng.integers(0, 255, (length, 32, 32, 3), dtype=np.uint8) for cam in cameras}
    return Episode(
        task="Lift",
        state=state,
        environment_state=env_state,
        action=action,
        reward=(alpha[:, 0] >= 1).astype(np.float32),
        done=np.arange(length) == length - 1,
        info=EpisodeInfo(
            profile=profile,
            operator="scripted" if profile == "ph" else f"op{seed % 2}",
            skill_tier="proficient" if profile == "ph" else ("better", "worse")[seed % 2],
            seed=seed,
        ),
        images=images,
    )


def make_dataset(
    root: Path, episodes: int = 4, length: int = 30, cameras: tuple[str, ...] = ()
) -> Path:
    """Write ``episodes`` synthetic demonstrations (half ph, half mh) under ``root``."""
    eps = [
        synthetic_episode(i, length, "ph" if i < episodes // 2 else "mh", cameras)
        for i in range(episodes)
    ]
    return write_dataset(eps, root, repo_id="kdpe_gym_test/synthetic_lift")
