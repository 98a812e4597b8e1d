"""ThreePieceAssembly (MimicGen): piece 1 into the base's hole, piece 2 over piece 1's fin.

Piece 1 is grasped by its fin (fingers closing across it), piece 2 by its knob; each is placed
by servoing the held piece (not the hand) over its goal, so the 6 mm (plate in hole) and 3 mm
(fin in slot) clearances are met. Every body's origin is its bounding-box centre: piece 1's
plate rests on the table inside the hole (centre 0.051 m above the table) and piece 2 rests on
piece 1's plate (centre 0.114 m above the table). The pieces start with their fin and slot
aligned and a top-down grasp keeps their heading, so no turn is needed.

A piece near the table's far edge is out of a vertical hand's comfortable reach: the elbow
straightens to its limit (a singularity from which OSC cannot pull the hand back). There the
hand is pitched about its closing axis, fingertips forward, which brings the wrist up to 0.1 m
closer to the robot; the pitch is kept until the piece is released, so the piece stays level.
Strategies: (0) low transport, (1) high transport, (2) high approach.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import (
    ScriptContext,
    nearest_yaw,
    pick,
    place_on,
    top_down,
    yaw_of,
)
from kdpe_gym.manipulation.datasets.experts.waypoints import CLOSED, Waypoint

PIECE_1_REST = 0.051
PIECE_2_REST = 0.114
"""Heights of the assembled pieces' centres above the table (metres)."""
GRASP_ABOVE_CENTRE = {"piece_1": 0.03, "piece_2": 0.055}
"""Grasp heights above each piece's centre: piece 1's fin, piece 2's knob."""
NEAR = 0.16
"""Distance (metres) from piece 1 at which piece 2 is raised for the final approach."""
REACH_PITCH = (0.68, 0.78, 0.6)
"""Horizontal reach from the robot's base (metres) at which the grasp starts to pitch, reach
at which the pitch is full, and the full pitch (radians)."""


def rot_y(angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the world y axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def reach_pitch(reach: float) -> float:
    """Pitch (radians) of the grasp of a piece ``reach`` metres from the robot's base."""
    start, full, pitch = REACH_PITCH
    return float(pitch * np.clip((reach - start) / (full - start), 0.0, 1.0))


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that assemble the three pieces (see the module docstring)."""
    env = ctx.env
    strategy = ctx.choose_strategy(3)
    table_z = env.robosuite_env.table_offset[2]
    base_xy = np.asarray(env.robosuite_env.robots[0].base_pos, dtype=np.float64)[:2]
    # Piece 2 must clear piece 1 (top 0.10 m) hanging 0.14 m below the hand, but the arm
    # straightens into a singularity if the hand goes much higher over the far half of the table.
    carry = table_z + (0.23 if strategy == 1 else 0.2)
    goals = {
        "piece_1": lambda: np.array([*env.object_poses()["base"][0][:2], table_z + PIECE_1_REST]),
        "piece_2": lambda: np.array(
            [*env.object_poses()["piece_1"][0][:2], table_z + PIECE_2_REST]
        ),
    }
    for piece in ("piece_1", "piece_2"):
        _, rot = env.object_poses()[piece]
        # Fingers close along the grip site's x axis: across piece 1's fin (along its y).
        rotation = top_down(nearest_yaw(yaw_of(rot) - np.pi / 2, np.pi))
        # The pieces start with yaw pi/2, so the fingers close along world y: pitching about y
        # keeps them closing across the fin / knob. A negative angle tips the fingertips to +x.
        reach = float(np.linalg.norm(env.object_poses()[piece][0][:2] - base_xy))
        rotation = rot_y(-reach_pitch(reach)) @ rotation
        lift = GRASP_ABOVE_CENTRE[piece]

        def grasp_point(name: str = piece, dz: float = lift) -> np.ndarray:
            return env.object_poses()[name][0] + np.array([0.0, 0.0, dz])

        yield from pick(
            ctx,
            grasp_point,
            rotation,
            approach_height=0.14 if strategy == 2 else 0.08,
            lift_height=0.12 if piece == "piece_1" else 0.05,
        )
        if piece == "piece_2":
            # Lifted high over the table's far half, the arm stretches into a straight elbow (a
            # singularity where OSC loses the orientation): carry piece 2 low until it is near
            # piece 1, and only then rise over it.
            here = ctx.follower.position.copy()
            goal_xy = goals[piece]()[:2]
            away = here[:2] - goal_xy
            if np.linalg.norm(away) > NEAR:
                near = np.array([*(goal_xy + away / np.linalg.norm(away) * NEAR), here[2]])
                yield Waypoint(near, rotation, CLOSED, tolerance=0.03, settle=10)
        yield from place_on(
            ctx,
            piece,
            goals[piece],
            rotation,
            carry_height=carry,
            release_drop=0.008,
            speed=1.0 if piece == "piece_1" else 0.6,
        )
