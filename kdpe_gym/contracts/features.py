"""The LeRobot feature names of datasets and policies, declared once.

The names LeRobot itself defines (``observation.state``, ``observation.environment_state``,
``observation.images``, ``action``, ``next.reward``, ``next.done``) are re-exported from
:mod:`lerobot.utils.constants`, so they are LeRobot's by construction. On top of them this
module names what kdpe-gym adds: one video feature per camera (``observation.images.<camera>``,
LeRobot's own convention for several cameras, which it leaves to users), the flattened MuJoCo
state kept for replay and export, and the original delta action of a converted robomimic file.

Importing this module imports ``lerobot`` (and through it ``torch``): the envs, which need no
LeRobot names, import :mod:`kdpe_gym.contracts.observations` instead.
"""

from __future__ import annotations

from lerobot.utils.constants import (
    ACTION,
    ACTION_PREFIX,
    DONE,
    OBS_ENV_STATE,
    OBS_IMAGES,
    OBS_STATE,
    REWARD,
)

__all__ = [
    "ACTION",
    "DELTA_ACTION",
    "DONE",
    "IMAGE_FEATURE_PREFIX",
    "OBS_ENV_STATE",
    "OBS_IMAGES",
    "OBS_STATE",
    "REWARD",
    "SIM_STATE",
    "camera_of_feature",
    "image_feature",
]

IMAGE_FEATURE_PREFIX = f"{OBS_IMAGES}."
"""Prefix of the per-camera image features: ``observation.images.``."""

SIM_STATE = "sim_state"
"""kdpe-gym's feature holding MuJoCo's flattened state (time, qpos, qvel) of each frame."""

DELTA_ACTION = f"{ACTION_PREFIX}delta"
"""kdpe-gym's feature holding a converted robomimic file's original 7-D delta action."""


def image_feature(camera: str) -> str:
    """The feature name of ``camera``'s images (``"agentview"`` ->
    ``"observation.images.agentview"``)."""
    return f"{IMAGE_FEATURE_PREFIX}{camera}"


def camera_of_feature(feature: str) -> str | None:
    """The camera of an image feature name, or ``None`` if ``feature`` is no image feature."""
    if feature.startswith(IMAGE_FEATURE_PREFIX) and len(feature) > len(IMAGE_FEATURE_PREFIX):
        return feature[len(IMAGE_FEATURE_PREFIX) :]
    return None
