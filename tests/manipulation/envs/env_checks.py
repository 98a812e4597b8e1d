"""What the robosuite env tests share: Gymnasium's and SB3's env checkers, two envs stepped in
lockstep, and holding the robot still while the objects settle."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Collection, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

SIMULATED_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object")
"""The observation keys that come from the simulation alone (no rendering)."""


def assert_checkers_pass(env_id: str, *, skip_render_check: bool = False, **kwargs: Any) -> None:
    """``gym.make(env_id, **kwargs)`` passes Gymnasium's and Stable-Baselines3's checkers."""
    env = gym.make(env_id, **kwargs)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # advice about unbounded/asymmetric Boxes only
            gym_check_env(env.unwrapped, skip_render_check=skip_render_check)
            sb3_check_env(env, warn=False)
    finally:
        env.close()


def slow_unless(ids: Sequence[str], fast: Collection[str]) -> list:
    """``ids`` as pytest parameters, each marked slow unless it is one of ``fast``."""
    return [pytest.param(i, marks=() if i in fast else pytest.mark.slow) for i in ids]


def assert_same_simulation(
    a: gym.Env, b: gym.Env, seed: int, steps: int = 3
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Reset ``a`` and ``b`` with ``seed``, hold ``a``'s start pose ``steps`` steps in both, and
    check that both simulate the same (robot and object observations, qpos and qvel).

    Returns both last observations, for the test to compare what should differ (the pixels of
    a colour-shifted env, for instance).
    """
    obs_a, _ = a.reset(seed=seed)
    obs_b, _ = b.reset(seed=seed)
    hold = a.unwrapped.hold_action()
    for _ in range(steps):
        obs_a, *_ = a.step(hold)
        obs_b, *_ = b.step(hold)
    for key in SIMULATED_KEYS:
        np.testing.assert_array_equal(obs_a[key], obs_b[key])
    for state_a, state_b in zip(
        a.unwrapped.get_sim_state(), b.unwrapped.get_sim_state(), strict=True
    ):
        np.testing.assert_array_equal(state_a, state_b)
    return obs_a, obs_b


def hold_still(
    env: gym.Env, steps: int, *, extra: int = 0, moving: Callable[[], bool] | None = None
) -> tuple[list[dict], list[float], list[bool]]:
    """Step ``env`` with the robot holding its pose: ``steps`` steps, then up to ``extra`` more
    while ``moving()`` says an object still moves. No step may truncate or report an error.

    Returns each step's info, reward and ``terminated``.
    """
    hold = env.unwrapped.hold_action()
    infos, rewards, terminated = [], [], []
    while len(infos) < steps or (moving is not None and len(infos) < steps + extra and moving()):
        _, reward, term, truncated, info = env.step(hold)
        assert not truncated and "error" not in info, info
        infos.append(info)
        rewards.append(reward)
        terminated.append(term)
    return infos, rewards, terminated
