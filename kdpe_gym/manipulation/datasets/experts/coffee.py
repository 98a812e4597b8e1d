"""Coffee (our MimicGen rebuild, :mod:`kdpe_gym.manipulation.envs.tasks.coffee`): pod into holder,
lid shut.

The pod (a cylinder, so any grasp heading holds it) is picked top-down by its upper half,
carried over the holder with the fingers' closing line parallel to the lid hinge (the hand's
long side then stays clear of the open lid), centred on the holder axis by its own measured
position in stages on the way down (the holder leaves 0.7 mm of play), lowered part-way in and
released so that it slides down to the holder floor; a pod that jams is tamped down with the
closed fingers; a pod that slips out of the grasp on the way over (shaky, fast operators) is
picked again from where it fell. The lid, open and leaning back over the tower, is then pushed
from behind past vertical, where gravity swings it shut, and pressed down. The machine stands
free on the table, so every target is read from the simulator when it is needed, and the hand
first moves away from the tower before turning (its long side would sweep into it).

Strategies: (0) grasp aligned with the hinge, low transport, push the lid at mid-height;
(1) grasp turned by +30 degrees, high transport, push the lid near its tip;
(2) grasp turned by -30 degrees, low transport, push the lid low.
"""

from __future__ import annotations

from collections.abc import Generator, Iterator
from dataclasses import dataclass

import numpy as np

from kdpe_gym.manipulation.datasets.experts.motions import (
    ScriptContext,
    nearest_yaw,
    pick,
    top_down,
    transport,
)
from kdpe_gym.manipulation.datasets.experts.waypoints import CLOSED, OPEN, Waypoint
from kdpe_gym.manipulation.envs.tasks.objects import HOLDER_HALF_HEIGHT, POD_HALF_HEIGHT

POD = "coffee_pod"
MACHINE = "coffee_machine"
GRASP_ABOVE_CENTRE = 0.012
"""Grip-site target above the pod's centre at the grasp: the fingers hold its upper half, so
they stay above the holder rim while the pod's lower half is inside, metres."""
RIM_GAP = 0.004
"""Height of the pod's bottom above the holder rim when it is first centred, metres."""
INSERT_DEPTH = 0.022
"""How far the pod's bottom is lowered into the holder before it is released, metres."""
AXIS_TOLERANCE = 0.0004
"""Largest distance (metres) of the pod's centre from the holder axis before it goes down."""
MAX_CORRECTION = 0.06
"""Largest horizontal shift (metres) of the hand while centring the pod; beyond it the pod is
taken as not following the hand (dropped)."""
SEATED_TOP = 0.030
"""Height of a seated pod's top above the holder's centre (floor at -0.016, pod 0.046 tall)."""
SEATED_TOLERANCE = 0.004
"""A pod whose centre is this much above its seated height is jammed, metres."""
FINGERTIP_BELOW_SITE = 0.004
"""Closed fingertips' depth below the grip site (Panda pads: 3.5 mm above, 8 mm half-height)."""
HELD_TOLERANCE = 0.02
"""Largest drift (metres) of the pod from its place in the hand before it counts as dropped."""
PICK_ATTEMPTS = 3
"""Picks tried before the script gives up on a pod that keeps slipping out."""
LID_SLOPE = np.tan(np.pi / 6)
"""Horizontal run per unit height of the open lid's back face (it leans back 30 degrees past
vertical, at robosuite's hinge limit 2 pi / 3)."""


@dataclass(frozen=True)
class MachineFrame:
    """Where the parts of the machine are now (world frame)."""

    holder: np.ndarray
    """Centre of the pod holder's bounding box."""
    hinge: np.ndarray
    """A point on the lid's hinge axis (the lid's upper rear edge)."""
    hinge_axis: np.ndarray
    front: np.ndarray
    """Horizontal unit vector from the hinge towards the holder: the way the lid closes."""


def machine_frame(env: object) -> MachineFrame:
    """Read the holder, hinge and closing direction of the (free-standing) machine."""
    rs = env.robosuite_env  # type: ignore[attr-defined]
    data = env.sim.data  # type: ignore[attr-defined]
    joint = env.sim.model.joint_name2id(rs.hinge_joint)  # type: ignore[attr-defined]
    holder = np.array(data.body_xpos[rs.obj_body_id["coffee_pod_holder"]], dtype=np.float64)
    hinge = np.array(data.xanchor[joint], dtype=np.float64)
    front = (holder - hinge) * np.array([1.0, 1.0, 0.0])
    return MachineFrame(
        holder=holder,
        hinge=hinge,
        hinge_axis=np.array(data.xaxis[joint], dtype=np.float64),
        front=front / np.linalg.norm(front),
    )


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that insert the pod and close the lid (see the module docstring)."""
    env = ctx.env
    strategy = ctx.choose_strategy(3)
    frame = machine_frame(env)
    # Closing line along the hinge: the grip site's x axis is (-sin yaw, cos yaw, 0).
    axis = frame.hinge_axis
    aligned = nearest_yaw(float(np.arctan2(-axis[0], axis[1])), np.pi)
    grasp_rot = top_down(aligned + (0.0, np.pi / 6, -np.pi / 6)[strategy])
    carry_rot = top_down(aligned)

    yield from _leave_machine(ctx)

    def grasp_point() -> np.ndarray:
        return env.object_poses()[POD][0] + np.array([0.0, 0.0, GRASP_ABOVE_CENTRE])

    carry_height = 0.20 if strategy == 1 else 0.12
    for _ in range(PICK_ATTEMPTS):
        yield from pick(ctx, grasp_point, grasp_rot, approach_height=0.08, lift_height=0.12)
        inserted = yield from _insert_pod(ctx, carry_rot, carry_height=carry_height)
        if inserted:
            break
    yield from _close_lid(ctx, carry_rot, push_height=(0.045, 0.06, 0.035)[strategy])


def _leave_machine(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Back the hand 6 cm away from the machine and 4 cm up, still unturned: at reset it hangs
    beside the tower, which its long side would hit when it turns to the grasp heading."""
    here = ctx.follower.position.copy()
    away = (here - ctx.env.object_poses()[MACHINE][0]) * np.array([1.0, 1.0, 0.0])
    away *= 0.06 / max(np.linalg.norm(away), 1e-9)
    target = here + away + np.array([0.0, 0.0, 0.04])
    yield Waypoint(target, ctx.follower.rotation.copy(), OPEN, tolerance=0.03, settle=5)


def _insert_pod(
    ctx: ScriptContext, rotation: np.ndarray, *, carry_height: float
) -> Generator[Waypoint, None, bool]:
    """Carry the held pod over the holder, centre it, insert it part-way, let go, tamp it.

    Returns False (after opening the hand) when the pod fell out of the grasp on the way over,
    so the caller picks it again; True once it has been let go over the holder.
    """
    env = ctx.env
    frame = machine_frame(env)
    rim = frame.holder[2] + HOLDER_HALF_HEIGHT
    above = np.array([frame.holder[0], frame.holder[1], rim + POD_HALF_HEIGHT + RIM_GAP])
    offset = env.object_poses()[POD][0] - env.eef_pose()[0]
    carry = np.array([above[0], above[1], rim + carry_height]) - offset
    yield from transport(ctx, carry, rotation, CLOSED, lift_to=carry[2], speed=0.8)
    drift = env.object_poses()[POD][0] - env.eef_pose()[0] - offset
    if np.linalg.norm(drift) > HELD_TOLERANCE:
        yield Waypoint(ctx.follower.position.copy(), rotation, OPEN, hold=8)
        return False
    # Centre the pod (not the hand) on the axis in stages on the way down: 3 cm above the
    # entry height, at it, and 1 mm above the rim, from where it goes straight in.
    for dz in (0.03, 0.0, 0.001 - RIM_GAP):
        holder = machine_frame(env).holder
        target = np.array([holder[0], holder[1], above[2] + dz])
        yield from _centre_on_axis(ctx, target, rotation)
    down = ctx.follower.position - np.array([0.0, 0.0, 0.001 + INSERT_DEPTH])
    yield Waypoint(down, rotation, CLOSED, tolerance=0.003, speed=0.15, steady=True, settle=20)
    yield Waypoint(down, rotation, OPEN, hold=10, steady=True, settle=0)
    clear = down + np.array([0.0, 0.0, 0.03])
    yield Waypoint(clear, rotation, OPEN, tolerance=0.01, settle=5)
    holder = machine_frame(env).holder
    if not _pod_seated(ctx, holder):
        # Jammed part-way (tilted against the wall): tamp it down with the closed fingers.
        yield Waypoint(clear, rotation, CLOSED, hold=8, steady=True)
        tamp = np.array([holder[0], holder[1], holder[2] + SEATED_TOP + FINGERTIP_BELOW_SITE])
        yield Waypoint(
            np.array([holder[0], holder[1], clear[2]]),
            rotation,
            CLOSED,
            tolerance=0.004,
            speed=0.4,
            steady=True,
        )
        yield Waypoint(tamp, rotation, CLOSED, tolerance=0.003, speed=0.2, steady=True, hold=5)
        yield Waypoint(clear, rotation, CLOSED, tolerance=0.01, settle=5)
    return True


def _close_lid(
    ctx: ScriptContext, rotation: np.ndarray, *, push_height: float
) -> Iterator[Waypoint]:
    """Push the open lid from behind (the tower side) past vertical, then press it down.

    ``push_height`` is the grip site's height above the hinge during the push.
    """
    frame = machine_frame(ctx.env)
    lift = np.array([0.0, 0.0, push_height])
    # Behind the lid's back face at that height, with room for the fingers.
    start = frame.hinge - (LID_SLOPE * push_height + 0.045) * frame.front + lift
    over = np.array([start[0], start[1], frame.hinge[2] + 0.17])
    yield from transport(ctx, over, rotation, CLOSED, lift_to=over[2])
    yield Waypoint(start, rotation, CLOSED, tolerance=0.01, speed=0.7, settle=20)
    past = frame.hinge + 0.03 * frame.front + lift
    yield Waypoint(past, rotation, CLOSED, tolerance=0.01, speed=0.5, settle=20)
    press = frame.hinge + 0.05 * frame.front + np.array([0.0, 0.0, 0.025])
    yield Waypoint(press, rotation, CLOSED, tolerance=0.01, speed=0.5, settle=20)
    yield Waypoint(press + np.array([0.0, 0.0, 0.06]), rotation, CLOSED, tolerance=0.02)


def _centre_on_axis(
    ctx: ScriptContext, target: np.ndarray, rotation: np.ndarray, *, iterations: int = 10
) -> Iterator[Waypoint]:
    """Shift the commanded hand until the held pod's centre is within ``AXIS_TOLERANCE`` of
    ``target`` in xy (and 3 mm in z), letting the arm settle before each measurement."""
    start = ctx.follower.position.copy()
    for _ in range(iterations):
        error = np.asarray(target) - ctx.env.object_poses()[POD][0]
        if np.linalg.norm(error[:2]) < AXIS_TOLERANCE and abs(error[2]) < 0.003:
            return
        command = ctx.follower.position + error
        if np.linalg.norm((command - start)[:2]) > MAX_CORRECTION:
            return  # the pod is not following the hand: stop correcting
        yield Waypoint(
            command, rotation, CLOSED, tolerance=0.001, speed=0.3, steady=True, settle=10, hold=6
        )


def _pod_seated(ctx: ScriptContext, holder: np.ndarray) -> bool:
    """Whether the pod rests on the holder floor (not jammed part-way in)."""
    pod = ctx.env.object_poses()[POD][0]
    seated_centre = holder[2] + SEATED_TOP - POD_HALF_HEIGHT
    return bool(pod[2] - seated_centre < SEATED_TOLERANCE)
