"""Square (robosuite ``NutAssemblySquare``): put the square nut over its peg.

The nut is grasped by its handle from above; after the grasp the nut's pose in the hand is
measured, and the hand target is the pose that puts the nut's centre over the peg with the
nut's square hole aligned to the peg (any quarter turn). Strategies: (0) direct transport,
(1) high transport, (2) a pre-alignment turn before the transport.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import (
    ScriptContext,
    nearest_yaw,
    pick,
    rot_z,
    top_down,
    transport,
    yaw_of,
)
from kdpe_gym.manipulation.datasets.experts.waypoints import CLOSED, OPEN, Waypoint

NUT = "SquareNut"
HANDLE_SITE = "SquareNut_handle_site"


def _pose(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = position
    return pose


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that put the nut on the peg (see the module docstring)."""
    env = ctx.env
    rs = env.robosuite_env
    sim = env.sim
    strategy = ctx.choose_strategy(3)
    site = sim.model.site_name2id(HANDLE_SITE)
    _, nut_rot = env.object_poses()[NUT]
    # The handle sticks out along the nut's x axis; this heading closes the fingers across it
    # (a quarter turn off, one finger lands inside the ring and later hits the peg).
    yaw = nearest_yaw(yaw_of(nut_rot), np.pi)
    grasp_rot = top_down(yaw)

    def handle_position() -> np.ndarray:
        # 5 mm out from the handle's centre: the finger pads (2 cm wide) then clear the ring
        # wall the handle sticks out of (its outer face is 1 cm from the handle's centre).
        handle = np.array(sim.data.site_xpos[site], dtype=np.float64)
        centre = env.object_poses()[NUT][0]
        towards = (centre - handle) * np.array([1.0, 1.0, 0.0])
        return handle - 0.005 * towards / max(np.linalg.norm(towards), 1e-9)

    yield from pick(ctx, handle_position, grasp_rot, approach_height=0.10, lift_height=0.12)
    hand_pos, hand_rot = env.eef_pose()
    nut_pos, nut_rot = env.object_poses()[NUT]
    nut_in_hand = np.linalg.inv(_pose(hand_rot, hand_pos)) @ _pose(nut_rot, nut_pos)
    peg = np.array(sim.data.body_xpos[rs.peg1_body_id], dtype=np.float64)
    table_z = rs.table_offset[2]
    # Any quarter turn of the nut fits the peg. Of those within a quarter turn or so of the
    # current heading, take the one that leaves the hand nearest the robot: the peg is close
    # to the arm's reach, and a far hand sags.
    base_yaw = nearest_yaw(yaw_of(nut_rot), np.pi / 2) - yaw_of(nut_rot)
    turns = [base_yaw + k * np.pi / 2 for k in (-1, 0, 1)]
    turns = [t for t in turns if abs(t) <= np.pi / 2 + 0.2]

    def hand_pose(turn: float, nut_center: np.ndarray) -> np.ndarray:
        return _pose(rot_z(turn) @ nut_rot, nut_center) @ np.linalg.inv(nut_in_hand)

    turn = min(turns, key=lambda t: hand_pose(t, peg)[0, 3])

    def hand_for(nut_center: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        hand = hand_pose(turn, nut_center)
        return hand[:3, 3], hand[:3, :3]

    carry = table_z + (0.26 if strategy == 1 else 0.22)
    above_pos, above_rot = hand_for(np.array([peg[0], peg[1], carry]))
    if strategy == 2:
        here = ctx.follower.position.copy()
        yield Waypoint(here, above_rot, CLOSED, tolerance=0.03, settle=5)
    yield from transport(ctx, above_pos, above_rot, CLOSED, lift_to=carry, speed=0.7)
    # The peg's top is 0.13 m above the table: stop 3 cm above it before going down.
    low_pos, low_rot = hand_for(np.array([peg[0], peg[1], table_z + 0.165]))
    yield Waypoint(low_pos, low_rot, CLOSED, tolerance=0.01, speed=0.5, steady=True, settle=30)
    # The loaded arm sags and lags under OSC: servo the nut (not the hand) over the peg.
    yield from _servo_over(ctx, np.array([peg[0], peg[1], table_z + 0.165]), low_rot)
    down = ctx.follower.position.copy()
    down[2] -= 0.135
    yield Waypoint(down, low_rot, CLOSED, tolerance=0.01, speed=0.4, steady=True, settle=30)
    yield Waypoint(down, low_rot, OPEN, hold=10, steady=True)
    yield Waypoint(down + np.array([0.0, 0.0, 0.1]), low_rot, OPEN, tolerance=0.03)


def _servo_over(
    ctx: ScriptContext, target: np.ndarray, rotation: np.ndarray, *, iterations: int = 8
) -> Iterator[Waypoint]:
    """Shift the commanded hand until the nut's centre is within 3 mm of ``target`` (xy) and
    1 cm (z)."""
    for _ in range(iterations):
        error = np.asarray(target) - ctx.env.object_poses()[NUT][0]
        if np.linalg.norm(error[:2]) < 0.003 and abs(error[2]) < 0.01:
            return
        command = ctx.follower.position + error
        yield Waypoint(
            command, rotation, CLOSED, tolerance=0.004, speed=0.5, steady=True, settle=15
        )
