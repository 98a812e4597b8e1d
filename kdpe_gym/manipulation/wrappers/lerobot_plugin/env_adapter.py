"""A gym wrapper presenting a kdpe-gym env with the observation keys LeRobot's eval loop reads.

``lerobot-eval`` converts observations with ``preprocess_observation``, which understands
``agent_pos`` (→ ``observation.state``), ``environment_state`` (→
``observation.environment_state``) and ``pixels`` (a dict of HWC uint8 cameras →
``observation.images.<camera>``). :class:`LeRobotObservationWrapper` builds those from the
robomimic keys with the same concatenation the dataset writer uses.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from kdpe_gym.manipulation.wrappers.observations import ENV_STATE_SOURCE, STATE_SOURCES


def camera_key(camera: str) -> str:
    """The env observation key of a camera (robomimic's ``<camera>_image``)."""
    return camera if camera.endswith("_image") else f"{camera}_image"


def camera_name(camera: str) -> str:
    """The LeRobot name of a camera (``agentview_image`` → ``agentview``)."""
    return camera.removesuffix("_image")


class LeRobotObservationWrapper(gym.ObservationWrapper):
    """Maps robomimic observation keys to ``agent_pos`` / ``environment_state`` / ``pixels``.

    Args:
        env: a kdpe-gym env (``Dict`` observation with robomimic keys).
        cameras: cameras to expose under ``pixels`` (names with or without ``_image``).
    """

    def __init__(self, env: gym.Env, cameras: Sequence[str] = ()) -> None:
        super().__init__(env)
        spaces = env.observation_space.spaces
        missing = [k for k in (*STATE_SOURCES, ENV_STATE_SOURCE) if k not in spaces]
        missing += [camera_key(c) for c in cameras if camera_key(c) not in spaces]
        if missing:
            raise KeyError(
                f"the env's observation lacks {missing} (it has {sorted(spaces)}); enable those "
                "observations/cameras when making the env"
            )
        self.cameras = tuple(cameras)
        state_dim = sum(int(spaces[k].shape[-1]) for k in STATE_SOURCES)
        out = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (state_dim,), np.float32),
            "environment_state": gym.spaces.Box(
                -np.inf, np.inf, spaces[ENV_STATE_SOURCE].shape, np.float32
            ),
        }
        if self.cameras:
            out["pixels"] = gym.spaces.Dict(
                {camera_name(c): spaces[camera_key(c)] for c in self.cameras}
            )
        self.observation_space = gym.spaces.Dict(out)
        self.metadata = {**env.metadata, "render_fps": env.metadata.get("render_fps", 20)}

    def observation(self, observation: dict) -> dict:
        """The LeRobot-keyed observation for one step."""
        state = np.concatenate([np.asarray(observation[k], np.float32) for k in STATE_SOURCES])
        out = {
            "agent_pos": state,
            "environment_state": np.asarray(observation[ENV_STATE_SOURCE], np.float32),
        }
        if self.cameras:
            out["pixels"] = {camera_name(c): observation[camera_key(c)] for c in self.cameras}
        return out

    @property
    def task_description(self) -> str:
        """The task's name, read by LeRobot's rollout for language-conditioned policies."""
        spec = self.env.spec
        return spec.id if spec is not None else type(self.env.unwrapped).__name__

    @property
    def task(self) -> str:
        """Same as :attr:`task_description`."""
        return self.task_description
