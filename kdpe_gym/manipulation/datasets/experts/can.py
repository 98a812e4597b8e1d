"""Can (robosuite ``PickPlaceCan``): move the can into its target bin.

Strategies: (0) grasp at the gripper's current heading, low transport; (1) grasp turned by
45 degrees, high transport; (2) grasp turned by -45 degrees, low transport.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import ScriptContext, pick, top_down, transport
from kdpe_gym.manipulation.datasets.experts.waypoints import CLOSED, OPEN, Waypoint


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that carry the can into its bin (see the module docstring)."""
    env = ctx.env
    rs = env.robosuite_env
    strategy = ctx.choose_strategy(3)
    yaw = (0.0, np.pi / 4, -np.pi / 4)[strategy]
    carry_z = rs.bin2_pos[2] + (0.30 if strategy == 1 else 0.22)
    rotation = top_down(yaw)
    name = rs.objects[rs.object_id].name if hasattr(rs, "object_id") else "Can"

    def can_position() -> np.ndarray:
        return env.object_poses()[name][0]

    yield from pick(ctx, can_position, rotation, approach_height=0.10, lift_height=0.15)
    goal = np.array(rs.target_bin_placements[rs.object_to_id[name.lower()]], dtype=np.float64)
    above = ctx.aim(np.array([goal[0], goal[1], carry_z]))
    yield from transport(ctx, above, rotation, CLOSED, lift_to=carry_z)
    drop = np.array([above[0], above[1], rs.bin2_pos[2] + 0.12])
    # The loaded arm sags a few centimetres below the command: do not wait for the exact height.
    yield Waypoint(drop, rotation, CLOSED, tolerance=0.05, settle=8, speed=0.7)
    yield Waypoint(drop, rotation, OPEN, hold=12, settle=0)
    yield Waypoint(drop + np.array([0.0, 0.0, 0.08]), rotation, OPEN, tolerance=0.03)
