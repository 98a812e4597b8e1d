"""The toy reach env, except that episodes with an odd seed raise in the middle of a step.

Importing registers ``KDPECrashingReach-v0``; ``gym.make("tests.benchmark.crashing_env:
KDPECrashingReach-v0")`` works in spawned worker processes too.
"""

import gymnasium as gym
import numpy as np

from tests.manipulation.wrappers.toy_env import TOY_HORIZON, ToyReachEnv

CRASH_ID = "KDPECrashingReach-v0"
CRASH_STEP = 5


class CrashingReachEnv(ToyReachEnv):
    """Raises ``RuntimeError`` at step 5 of every episode whose seed is odd."""

    def reset(self, *, seed=None, options=None):
        self._crash = seed is not None and seed % 2 == 1
        self._t = 0
        return super().reset(seed=seed, options=options)

    def step(self, action):
        self._t += 1
        if self._crash and self._t == CRASH_STEP:
            raise RuntimeError("simulated physics failure")
        return super().step(action)


if CRASH_ID not in gym.registry:
    gym.register(CRASH_ID, entry_point=CrashingReachEnv, max_episode_steps=TOY_HORIZON)


RESET_CRASH_ID = "KDPEResetCrashReach-v0"
NAN_ID = "KDPENaNReach-v0"


class ResetCrashingReachEnv(ToyReachEnv):
    """Raises ``RuntimeError`` in ``reset`` for every seed that is a multiple of 3."""

    def reset(self, *, seed=None, options=None):
        if seed is not None and seed % 3 == 0:
            raise RuntimeError("simulated scene-building failure")
        return super().reset(seed=seed, options=options)


class NaNReachEnv(ToyReachEnv):
    """Returns NaN end-effector positions from step 3 on, in episodes whose seed is ≡ 1 mod 3."""

    def reset(self, *, seed=None, options=None):
        self._nan = seed is not None and seed % 3 == 1
        self._t = 0
        return super().reset(seed=seed, options=options)

    def step(self, action):
        self._t += 1
        obs, reward, terminated, truncated, info = super().step(action)
        if self._nan and self._t >= 3:
            obs = dict(obs, robot0_eef_pos=np.full(3, np.nan, np.float32))
        return obs, reward, terminated, truncated, info


for _id, _entry in ((RESET_CRASH_ID, ResetCrashingReachEnv), (NAN_ID, NaNReachEnv)):
    if _id not in gym.registry:
        gym.register(_id, entry_point=_entry, max_episode_steps=TOY_HORIZON)
