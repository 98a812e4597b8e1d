"""StackThree (MimicGen): red cube A onto green cube B, then blue cube C onto A.

Each cube is grasped top-down across the pair of faces whose closing line keeps the fingers
farthest from the other cubes, and placed by servoing the held cube (not the hand) over its
support. Strategies: (0) low transport, (1) high transport, (2) high approach, low transport.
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
from kdpe_gym.manipulation.envs.tasks.stack_three import CUBE_HALF_SIZES as HALF


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that stack A on B and C on A (see the module docstring)."""
    env = ctx.env
    strategy = ctx.choose_strategy(3)
    carry = env.robosuite_env.table_offset[2] + (0.22 if strategy == 1 else 0.16)
    for held, support in (("cubeA", "cubeB"), ("cubeC", "cubeA")):
        rotation = top_down(clear_grasp_yaw(env, held, HALF))

        def centre(name: str = held) -> np.ndarray:
            return env.object_poses()[name][0]

        yield from pick(
            ctx,
            centre,
            rotation,
            approach_height=0.14 if strategy == 2 else 0.08,
            lift_height=0.10,
        )
        height = HALF[held] + HALF[support] + 0.003

        def on_top(name: str = support, dz: float = height) -> np.ndarray:
            return env.object_poses()[name][0] + np.array([0.0, 0.0, dz])

        yield from place_on(ctx, held, on_top, rotation, carry_height=carry)
