"""Stack (robosuite ``Stack``): the red cube A onto the green cube B.

Cube A is grasped top-down across the face pair whose closing line keeps the fingers clear of
cube B (the shared :func:`~kdpe_gym.manipulation.datasets.experts.motions.clear_grasp_yaw`), and
placed by
servoing the held cube (not the hand) over B. Strategies: (0) low approach, low transport;
(1) low approach, high transport; (2) high approach, low transport with a slower carry.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import (
    ScriptContext,
    clear_grasp_yaw,
    pick,
    place_on,
    top_down,
)
from kdpe_gym.manipulation.datasets.experts.waypoints import Waypoint

HALF = {"cubeA": 0.02, "cubeB": 0.025}
"""Half-sizes of robosuite's Stack cubes (fixed in robosuite 1.5), metres."""

STACK_GAP = 0.003
"""Height above contact at which cube A is released onto B, metres."""


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that put cube A on cube B (see the module docstring)."""
    env = ctx.env
    strategy = ctx.choose_strategy(3)
    table_z = env.robosuite_env.table_offset[2]
    carry = table_z + (0.22 if strategy == 1 else 0.15)
    rotation = top_down(clear_grasp_yaw(env, "cubeA", ["cubeB"]))

    def cube_a() -> np.ndarray:
        return env.object_poses()["cubeA"][0]

    yield from pick(
        ctx, cube_a, rotation, approach_height=0.14 if strategy == 2 else 0.08, lift_height=0.10
    )

    def on_b() -> np.ndarray:
        lift = HALF["cubeA"] + HALF["cubeB"] + STACK_GAP
        return env.object_poses()["cubeB"][0] + np.array([0.0, 0.0, lift])

    yield from place_on(
        ctx, "cubeA", on_b, rotation, carry_height=carry, speed=0.8 if strategy == 2 else 1.0
    )
