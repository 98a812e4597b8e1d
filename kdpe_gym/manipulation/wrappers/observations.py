"""From kdpe-gym observations to a checkpoint's LeRobot features, and the check that they match.

kdpe-gym environments return robomimic-style ``Dict`` observations (``robot0_eef_pos``,
``robot0_eef_quat``, ``robot0_gripper_qpos``, ``object``, ``<camera>_image``). Datasets written
by :mod:`kdpe_gym.manipulation.datasets.lerobot_io` — and so the checkpoints trained on them — use
LeRobot's
keys: ``observation.state`` (eef pos | quat | gripper qpos, 9-D), ``observation.environment_state``
(the object vector) and ``observation.images.<camera>``. :class:`ObservationAdapter` maps one to
the other; :func:`check_compatibility` compares both sides before the first step and names the
two layouts when they differ.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch

from kdpe_gym.contracts.features import (
    IMAGE_FEATURE_PREFIX,
    OBS_ENV_STATE,
    OBS_STATE,
    camera_of_feature,
)
from kdpe_gym.contracts.observations import OBJECT_KEY, ROBOT_STATE_KEYS, image_key

# The env keys each feature is built from, under the names this module's users import.
ENV_STATE_SOURCE = OBJECT_KEY
STATE_SOURCES: tuple[str, ...] = ROBOT_STATE_KEYS
"""Env keys concatenated, in this order, into ``observation.state`` (matches the dataset writer)."""


class LayoutMismatchError(ValueError):
    """A checkpoint's observations or actions do not match the environment's."""


def _space_shape(space, key: str) -> tuple[int, ...] | None:
    spaces = getattr(space, "spaces", None)
    if spaces is None or key not in spaces:
        return None
    return tuple(spaces[key].shape)


def image_source(feature_key: str, available: Mapping[str, object]) -> str | None:
    """The env key holding the camera of ``observation.images.<camera>`` (``<camera>`` itself or
    ``<camera>_image``), or ``None`` if the env has neither."""
    camera = camera_of_feature(feature_key) or feature_key
    for candidate in (camera, image_key(camera)):
        if candidate in available:
            return candidate
    return None


class ObservationAdapter:
    """Turns env observations into per-step LeRobot observations for given input features.

    Args:
        input_features: the checkpoint's observation keys and per-step shapes, e.g.
            ``{"observation.state": (9,), "observation.environment_state": (10,)}``; images are
            channel-first ``(3, H, W)``.
    """

    def __init__(self, input_features: Mapping[str, tuple[int, ...]]) -> None:
        unknown = [
            k
            for k in input_features
            if k not in (OBS_STATE, OBS_ENV_STATE) and not k.startswith(IMAGE_FEATURE_PREFIX)
        ]
        if unknown:
            raise LayoutMismatchError(
                f"the checkpoint expects observation keys {unknown} that kdpe-gym environments do "
                f"not provide; known keys are {OBS_STATE}, {OBS_ENV_STATE} and "
                f"{IMAGE_FEATURE_PREFIX}<camera>"
            )
        self.input_features = {k: tuple(v) for k, v in input_features.items()}

    def describe(self) -> str:
        """The checkpoint side of the layout, for error messages."""
        return ", ".join(f"{k} {v}" for k, v in self.input_features.items())

    def is_batched(self, observation: Mapping[str, np.ndarray]) -> bool:
        """Whether ``observation`` comes from a vector env (a leading batch dimension)."""
        probe = ROBOT_STATE_KEYS[0]
        if probe not in observation:
            raise LayoutMismatchError(
                f"the observation has keys {sorted(observation)}, but a kdpe-gym observation has "
                f"{list(ROBOT_STATE_KEYS)}; the checkpoint expects {self.describe()}"
            )
        return np.ndim(observation[probe]) == 2

    def convert(self, observation: Mapping[str, np.ndarray]) -> dict[str, torch.Tensor]:
        """(B, ...) float32 tensors under the checkpoint's keys; images as (B, 3, H, W) in [0, 1].

        An unbatched observation becomes a batch of one.
        """
        batched = self.is_batched(observation)
        out: dict[str, torch.Tensor] = {}
        for key, shape in self.input_features.items():
            if key == OBS_STATE:
                parts = [self._source(observation, k, key) for k in ROBOT_STATE_KEYS]
                value = np.concatenate([np.asarray(p, dtype=np.float32) for p in parts], axis=-1)
            elif key == OBS_ENV_STATE:
                # A copy: the policy keeps this frame in its history, and a caller may reuse
                # the observation's buffer for the next step (vector envs and the benchmark do).
                value = np.array(self._source(observation, OBJECT_KEY, key), np.float32)
            else:
                source = image_source(key, observation)
                if source is None:
                    raise LayoutMismatchError(
                        f"the checkpoint expects camera {key} but the observation has keys "
                        f"{sorted(observation)}; make the env with that camera enabled"
                    )
                img = np.asarray(observation[source])
                img = np.moveaxis(img, -1, -3).astype(np.float32) / 255.0
                value = img
            tensor = torch.from_numpy(np.ascontiguousarray(value))
            if not batched:
                tensor = tensor.unsqueeze(0)
            if tuple(tensor.shape[1:]) != shape:
                raise LayoutMismatchError(
                    f"{key} built from the env has per-step shape {tuple(tensor.shape[1:])}, the "
                    f"checkpoint expects {shape} (checkpoint layout: {self.describe()})"
                )
            out[key] = tensor
        return out

    def _source(self, observation: Mapping[str, np.ndarray], env_key: str, feature: str):
        if env_key not in observation:
            raise LayoutMismatchError(
                f"the checkpoint's {feature} needs env key {env_key!r}, which the observation "
                f"(keys {sorted(observation)}) lacks; checkpoint layout: {self.describe()}"
            )
        return observation[env_key]

    def expected_from_space(self, observation_space) -> dict[str, tuple[int, ...]]:
        """What the env's observation space would produce for each checkpoint key."""
        got: dict[str, tuple[int, ...]] = {}
        spaces = getattr(observation_space, "spaces", {}) or {}
        for key in self.input_features:
            if key == OBS_STATE:
                shapes = [_space_shape(observation_space, k) for k in ROBOT_STATE_KEYS]
                if all(s is not None for s in shapes):
                    got[key] = (sum(s[-1] for s in shapes),)
            elif key == OBS_ENV_STATE:
                shape = _space_shape(observation_space, OBJECT_KEY)
                if shape is not None:
                    got[key] = shape
            else:
                source = image_source(key, spaces)
                if source is not None:
                    h, w, c = spaces[source].shape
                    got[key] = (c, h, w)
        return got


def check_compatibility(
    adapter: ObservationAdapter,
    action_dim: int,
    layout_dim: int,
    observation_space=None,
    action_space=None,
) -> None:
    """Raise :class:`LayoutMismatchError` if the checkpoint and the env disagree.

    Compares the action width of the checkpoint, the selector's :class:`ActionLayout` and (if
    given) the env's action space, then each observation key the checkpoint needs against what
    the env's observation space provides.
    """
    if action_dim != layout_dim:
        raise LayoutMismatchError(
            f"the checkpoint outputs {action_dim}-D actions but the selection layout is "
            f"{layout_dim}-D; pass the ActionLayout that describes the checkpoint's actions"
        )
    if action_space is not None:
        env_dim = int(np.prod(action_space.shape))
        if env_dim != action_dim:
            raise LayoutMismatchError(
                f"the checkpoint outputs {action_dim}-D actions, the env expects {env_dim}-D "
                f"({action_space}); use an env with the checkpoint's action layout (kdpe-gym's "
                "10-D absolute pos|rot6d|gripper) or a checkpoint trained for this env"
            )
    if observation_space is not None:
        got = adapter.expected_from_space(observation_space)
        if got != adapter.input_features:
            env_keys = sorted(getattr(observation_space, "spaces", {}) or {})
            raise LayoutMismatchError(
                f"observation mismatch: the checkpoint expects {adapter.describe()}; the env "
                f"(keys {env_keys}) provides {got or 'none of them'}"
            )
