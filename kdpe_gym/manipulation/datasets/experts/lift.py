"""Lift: pick the cube up from the table.

Strategies: (0) top-down grasp across the cube faces nearest the gripper's heading, low
approach; (1) the same grasp turned a quarter turn (the other pair of faces); (2) a high
approach with a slow final descent.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import (
    ScriptContext,
    nearest_yaw,
    pick,
    top_down,
    yaw_of,
)
from kdpe_gym.manipulation.datasets.experts.waypoints import Waypoint


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that lift the cube (see the module docstring for the strategies)."""
    env = ctx.env
    strategy = ctx.choose_strategy(3)
    _, cube_rot = env.object_poses()["cube"]
    yaw = nearest_yaw(yaw_of(cube_rot), np.pi / 2)
    if strategy == 1:
        yaw = yaw + (np.pi / 2 if yaw < 0 else -np.pi / 2)
    approach = 0.16 if strategy == 2 else 0.08

    def cube_position() -> np.ndarray:
        return env.object_poses()["cube"][0] + np.array([0.0, 0.0, -0.005])

    yield from pick(ctx, cube_position, top_down(yaw), approach_height=approach, lift_height=0.15)
