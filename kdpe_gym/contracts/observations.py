"""The observation keys of the manipulation envs, declared once.

Every manipulation env returns a robomimic-style ``Dict`` observation: the robot's low-dim
state under :data:`ROBOT_STATE_KEYS` (in this order, which is also the order in which datasets
and policies concatenate them into LeRobot's ``observation.state``), the task objects' state
under :data:`OBJECT_KEY` and one uint8 H×W×3 image per camera under :func:`image_key`. The
env, the dataset writers, the robomimic converter and the policy adapters all read these names
from here, so a renamed key is renamed everywhere.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

EEF_POS_KEY = "robot0_eef_pos"
"""Grip-site position in the world frame (3)."""
EEF_QUAT_KEY = "robot0_eef_quat"
"""Grip-site orientation, quaternion xyzw (4)."""
GRIPPER_QPOS_KEY = "robot0_gripper_qpos"
"""Finger joint positions (2)."""

ROBOT_STATE_SIZES: Mapping[str, int] = {EEF_POS_KEY: 3, EEF_QUAT_KEY: 4, GRIPPER_QPOS_KEY: 2}
"""Each robot key and its size, in concatenation order."""
ROBOT_STATE_KEYS: tuple[str, ...] = tuple(ROBOT_STATE_SIZES)
"""The robot's low-dim keys, in the order they are concatenated into the robot state."""
ROBOT_STATE_DIM: int = sum(ROBOT_STATE_SIZES.values())
"""Width of the concatenated robot state (9)."""

OBJECT_KEY = "object"
"""The task objects' state vector (robosuite's object observables, concatenated)."""

IMAGE_SUFFIX = "_image"
"""Suffix of camera keys: camera ``agentview`` is observed under ``agentview_image``."""


def image_key(camera: str) -> str:
    """The observation key of ``camera``'s image (``"agentview"`` -> ``"agentview_image"``)."""
    return f"{camera}{IMAGE_SUFFIX}"


def camera_of(key: str) -> str | None:
    """The camera an observation key holds the image of, or ``None`` if it is no image key."""
    if key.endswith(IMAGE_SUFFIX) and len(key) > len(IMAGE_SUFFIX):
        return key[: -len(IMAGE_SUFFIX)]
    return None


def split_robot_state(state: Any) -> dict[str, Any]:
    """The robot keys of a concatenated robot state (..., 9): the inverse of concatenating
    :data:`ROBOT_STATE_KEYS` along the last axis. Works on numpy arrays and torch tensors."""
    if state.shape[-1] != ROBOT_STATE_DIM:
        raise ValueError(
            f"a robot state has {ROBOT_STATE_DIM} entries ({dict(ROBOT_STATE_SIZES)}), "
            f"got shape {tuple(state.shape)}"
        )
    parts: dict[str, Any] = {}
    start = 0
    for key, size in ROBOT_STATE_SIZES.items():
        parts[key] = state[..., start : start + size]
        start += size
    return parts
