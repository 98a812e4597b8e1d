"""Run one scripted demonstration and record it frame by frame.

``run_expert(task, operator, seed)`` makes the ``kdpe_gym`` environment in the 10-D absolute
action mode, resets it with ``seed``, drives the task's script with the operator's behaviour and
returns every observation (the one before each action), action, reward and the flattened
simulator state. The same (task, operator, seed) always gives the same arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import ScriptContext
from kdpe_gym.manipulation.datasets.experts.operators import Operator, operator_rng
from kdpe_gym.manipulation.datasets.experts.waypoints import WaypointFollower

SETTLE_STEPS = 20
"""Steps the hand keeps still after the script ends, for a success that needs a moment (a
dropped can falling into its bin)."""


@dataclass
class Rollout:
    """The record of one scripted episode (arrays with one row per executed action)."""

    observations: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    sim_states: np.ndarray
    success: bool
    error: str | None = None

    def __len__(self) -> int:
        return int(self.actions.shape[0])


def default_horizon(task: str, profile: str) -> int:
    """The time limit of a demonstration: the registry's evaluation horizon for ph; for mh the
    task's ``mh_collection_horizon``, by default RoboMimic's rule of 100 steps more."""
    from kdpe_gym.registry import task_spec

    spec = task_spec(task)
    if profile != "mh":
        return spec.horizon
    return spec.mh_collection_horizon or spec.horizon + 100


def make_env(
    task: str, *, cameras: Sequence[str] = (), image_size: int = 84, horizon: int | None = None
) -> Any:
    """The ``kdpe_gym`` environment an expert drives (10-D absolute actions)."""
    import gymnasium as gym

    from kdpe_gym.registry import register_envs, task_spec

    register_envs()
    spec = task_spec(task)
    kwargs: dict[str, Any] = {"action_mode": "abs_rot6d"}
    if cameras:
        kwargs.update(obs_mode="both", cameras=tuple(cameras), image_size=image_size)
    if horizon is not None:
        kwargs["max_episode_steps"] = horizon
    return gym.make(spec.env_id(), **kwargs)


def run_expert(env: Any, task: str, operator: Operator, seed: int) -> Rollout:
    """Reset ``env`` with ``seed`` and record the task's scripted demonstration."""
    from kdpe_gym.manipulation.datasets.experts import script_for
    from kdpe_gym.registry import task_spec

    name = task_spec(task).name
    script = script_for(name)
    u = env.unwrapped
    obs, info = env.reset(seed=int(seed))
    frames: list[dict[str, np.ndarray]] = []
    actions: list[np.ndarray] = []
    rewards: list[float] = []
    sim_states: list[np.ndarray] = []
    outcome: dict[str, Any] = {"success": bool(info.get("is_success", False)), "error": None}
    current = {"obs": obs}

    def step(action: np.ndarray) -> bool:
        frames.append(current["obs"])
        sim_states.append(np.array(u.sim.get_state().flatten(), dtype=np.float64))
        new_obs, reward, terminated, truncated, step_info = env.step(action)
        actions.append(np.asarray(action, dtype=np.float32))
        rewards.append(float(reward))
        current["obs"] = new_obs
        outcome["success"] = bool(step_info.get("is_success", False))
        outcome["error"] = step_info.get("error")
        return not (terminated or truncated)

    position, rotation = u.eef_pose()
    rng = operator_rng(name, operator, seed)
    follower = WaypointFollower(step, lambda: u.eef_pose()[0], position, rotation, operator, rng)
    ctx = ScriptContext(env=u, operator=operator, rng=rng, follower=follower)
    for waypoint in script(ctx):
        if not follower.go(waypoint):
            break
    if follower.alive:
        for _ in range(SETTLE_STEPS):
            if not follower.hold(1, steady=True):
                break
    if not actions:
        raise RuntimeError(f"the {name} script produced no action for seed {seed}")
    keys = frames[0].keys()
    return Rollout(
        observations={k: np.stack([f[k] for f in frames]) for k in keys},
        actions=np.stack(actions),
        rewards=np.asarray(rewards, dtype=np.float32),
        sim_states=np.stack(sim_states),
        success=outcome["success"],
        error=outcome["error"],
    )
