"""The toy reach env, except that episodes with an odd seed raise in the middle of a step.

Importing registers ``KDPECrashingReach-v0``; ``gym.make("tests.benchmark.crashing_env:
KDPECrashingReach-v0")`` works in spawned worker processes too.
"""

import gymnasium as gym

from tests.wrappers.toy_env import TOY_HORIZON, ToyReachEnv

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
