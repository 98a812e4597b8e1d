"""A fast stand-in env with kdpe-gym's observation and action contract (no simulator).

The end effector moves toward the commanded absolute position (at most 5 cm per step); the
episode succeeds when it is within 3 cm of the object. Importing this module registers
``KDPEToyReach-v0`` (24 steps), so
``gym.make("tests.manipulation.wrappers.toy_env:KDPEToyReach-v0")`` works
in a fresh process too.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np

TOY_ID = "KDPEToyReach-v0"
TOY_HORIZON = 24


class ToyReachEnv(gym.Env):
    """robomimic-keyed observations, 10-D absolute pos|rot6d|gripper actions."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        action_dim: int = 10,
        with_object: bool = True,
        render_mode=None,
        obs_mode: str = "low_dim",
        cameras: tuple[str, ...] = (),
        image_size: int = 32,
    ) -> None:
        box = lambda n: gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)  # noqa: E731
        spaces = {
            "robot0_eef_pos": box(3),
            "robot0_eef_quat": box(4),
            "robot0_gripper_qpos": box(2),
        }
        if with_object:
            spaces["object"] = box(10)
        self.cameras = tuple(cameras) if obs_mode != "low_dim" else ()
        self.image_size = image_size
        for cam in self.cameras:
            spaces[f"{cam}_image"] = gym.spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Box(-2.0, 2.0, (action_dim,), np.float32)
        self.render_mode = render_mode
        self._eef = np.zeros(3)
        self._target = np.zeros(3)

    def _obs(self) -> dict:
        obs = {
            "robot0_eef_pos": self._eef.astype(np.float32),
            "robot0_eef_quat": np.array([1.0, 0, 0, 0], np.float32),
            "robot0_gripper_qpos": np.array([0.04, -0.04], np.float32),
        }
        if "object" in self.observation_space.spaces:
            obs["object"] = np.concatenate(
                [self._target, [0, 0, 0, 1], self._target - self._eef]
            ).astype(np.float32)
        for cam in self.cameras:
            obs[f"{cam}_image"] = np.full((self.image_size, self.image_size, 3), 128, np.uint8)
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._target = np.array([0.0, 0.0, 0.82]) + self.np_random.uniform(-0.05, 0.05, 3) * [
            1,
            1,
            0,
        ]
        self._eef = np.array([-0.1, 0.0, 1.0])
        return self._obs(), {"is_success": False}

    def step(self, action):
        delta = np.asarray(action[:3], dtype=np.float64) - self._eef
        self._eef = self._eef + delta * min(1.0, 0.05 / max(np.linalg.norm(delta), 1e-9))
        success = bool(np.linalg.norm(self._eef - self._target) < 0.03)
        return self._obs(), float(success), success, False, {"is_success": success}

    def render(self):
        frame = np.zeros((32, 32, 3), np.uint8)
        frame[..., 0] = 255
        return frame


if TOY_ID not in gym.registry:
    gym.register(TOY_ID, entry_point=ToyReachEnv, max_episode_steps=TOY_HORIZON)

TOY_NO_OBJECT_ID = "KDPEToyReachNoObject-v0"
"""The toy env without the ``object`` key: a checkpoint trained with it does not fit."""
if TOY_NO_OBJECT_ID not in gym.registry:
    gym.register(
        TOY_NO_OBJECT_ID,
        entry_point=ToyReachEnv,
        max_episode_steps=TOY_HORIZON,
        kwargs={"with_object": False},
    )
