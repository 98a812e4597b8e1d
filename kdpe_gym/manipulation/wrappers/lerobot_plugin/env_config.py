"""The ``kdpe_gym`` LeRobot env type: kdpe-gym tasks inside ``lerobot-eval`` / ``lerobot-train``.

``--env.type=kdpe_gym --env.task=Lift`` makes ``gym.make("kdpe_gym/Lift-v0")`` wrapped by
:class:`~kdpe_gym.manipulation.wrappers.lerobot_plugin.env_adapter.LeRobotObservationWrapper`, and
declares
the features LeRobot derives policy inputs from (``agent_pos`` → ``observation.state``,
``environment_state`` → ``observation.environment_state``, ``pixels/<camera>`` →
``observation.images.<camera>``, 10-D ``action``). ``--env.env_id`` names any other Gymnasium id
with the same observation contract (including ``module:Name-v0`` ids).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from kdpe_gym.contracts.control import CONTROL_FREQUENCY_HZ
from kdpe_gym.contracts.features import ACTION, OBS_ENV_STATE, OBS_STATE, image_feature
from kdpe_gym.manipulation.wrappers.lerobot_plugin.env_adapter import (
    LeRobotObservationWrapper,
    camera_name,
)

STATE_DIM = 9


@EnvConfig.register_subclass("kdpe_gym")
@dataclass
class KDPEGymEnvConfig(EnvConfig):
    """A kdpe-gym task for LeRobot.

    Attributes:
        task: task name (``Lift``, ``Can``, ...) → gym id ``kdpe_gym/<task>-v0``.
        env_id: explicit Gymnasium id overriding ``task`` (``module:Name-v0`` imports ``module``).
        episode_length: step limit (``None``: the env's own horizon).
        cameras: cameras exposed as images (e.g. ``["agentview"]``); none for low-dim policies.
        image_size: image height/width declared for each camera.
        env_state_dim: size of the object-state vector (``None``: read from the env once).
    """

    task: str | None = "Lift"
    env_id: str | None = None
    fps: int = CONTROL_FREQUENCY_HZ
    episode_length: int | None = None
    cameras: list[str] = field(default_factory=list)
    image_size: int = 84
    env_state_dim: int | None = None
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.env_state_dim is None:
            probe = self._make_raw()
            self.env_state_dim = int(probe.observation_space.spaces["object"].shape[-1])
            if self.episode_length is None and probe.spec is not None:
                self.episode_length = probe.spec.max_episode_steps
            probe.close()
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(10,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(self.env_state_dim,)),
        }
        self.features_map = {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
        }
        for camera in self.cameras:
            name = camera_name(camera)
            self.features[f"pixels/{name}"] = PolicyFeature(
                type=FeatureType.VISUAL, shape=(self.image_size, self.image_size, 3)
            )
            self.features_map[f"pixels/{name}"] = image_feature(name)

    @property
    def gym_id(self) -> str:
        """The Gymnasium id this config makes."""
        if self.env_id:
            return self.env_id
        if not self.task:
            raise ValueError("set --env.task (e.g. Lift) or --env.env_id")
        return f"kdpe_gym/{self.task}-v0"

    @property
    def gym_kwargs(self) -> dict:
        """Keyword arguments of ``gym.make``."""
        kwargs: dict = {"render_mode": "rgb_array"}
        if self.cameras:
            kwargs.update(obs_mode="both", cameras=list(self.cameras), image_size=self.image_size)
        if self.episode_length is not None:
            kwargs["max_episode_steps"] = int(self.episode_length)
        return kwargs

    def _make_raw(self) -> gym.Env:
        import kdpe_gym  # noqa: F401  (registers the kdpe_gym/* ids)

        return gym.make(self.gym_id, disable_env_checker=True, **self.gym_kwargs)

    def make_one(self) -> gym.Env:
        """One env with LeRobot's observation keys."""
        return LeRobotObservationWrapper(self._make_raw(), cameras=self.cameras)

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        """``{"kdpe_gym": {0: VectorEnv}}`` of ``n_envs`` wrapped envs (LeRobot's contract)."""
        from gymnasium.vector import AutoresetMode

        if use_async_envs and n_envs > 1:
            vec = gym.vector.AsyncVectorEnv(
                [self.make_one for _ in range(n_envs)],
                autoreset_mode=AutoresetMode.SAME_STEP,
                context="forkserver",
            )
        else:
            vec = gym.vector.SyncVectorEnv(
                [self.make_one for _ in range(n_envs)], autoreset_mode=AutoresetMode.SAME_STEP
            )
        return {self.type: {0: vec}}
