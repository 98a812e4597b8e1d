"""ToolHang (robosuite): insert the frame's post into the stand, then hang the tool on its hook.

The frame (a post with a horizontal arm on top, a short hook pointing up at the arm's end) lies
on the table; it is grasped top-down by its grip, lifted, turned upright with its arm along a
table axis, its tip servoed over the stand's 1 cm square hole and lowered in. The tool (a
wrench: a handle with a ring at one end) is grasped top-down by its grip and carried, flat, so
that its ring is over the hook; the ring is lowered around the hook and then tipped about its
inner edge until it hangs on the arm (the hook is too tall for the ring to slide over it
horizontally). Every target is computed from the object's measured pose in the hand, so a
grasp a few millimetres off is compensated; the tip and the ring are servoed, not the hand.

The frame's arm is set to point towards the robot (see ``ARM_DIRECTION``). The tool is
carried with its handle sideways (perpendicular to the arm), so the hand stays within easy reach
over the hook, and it swings down to hang once released. Strategies: (0, 1) tool carried
0.10 m above the arm, (2) carried 0.16 m above it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from kdpe_gym.geometry.rotations import axis_angle_to_matrix
from kdpe_gym.manipulation.datasets.experts.motions import (
    ScriptContext,
    nearest_yaw,
    pick,
    servo_point,
    top_down,
)
from kdpe_gym.manipulation.datasets.experts.waypoints import CLOSED, OPEN, Waypoint

UP = np.array([0.0, 0.0, 1.0])
ARM_DIRECTION = np.array([-1.0, 0.0, 0.0])
"""World direction of the frame's arm (post to hook) once inserted: towards the robot. The frame
is then held by a hand pointing left (+y), which the Panda reaches with its wrist mid-range;
an arm along +y needs a hand pointing forward, which flips the wrist (joint 5 at its limit) and
leaves it stuck at joint limits when it turns back down for the tool."""
TIP_ABOVE_HOLE = 0.03
"""Height of the frame's tip above the stand's hole before it goes in (metres)."""
TIP_DEPTH = 0.12
"""How far the tip goes down into the 0.15 m tall mount (success needs about 0.105)."""
RING_HALF_HEIGHT = 0.0035
RING_INNER = 0.0097
"""Half thickness of the tool's ring and the distance of its inner faces from its centre."""
ARM_HALF = 0.00375
"""Half thickness of the frame's arm."""
TIP_STEPS = 12
"""Sub-waypoints of the ring's tipping about its inner edge."""
TIP_HOLD = 2
"""Steps held at each tipping sub-waypoint, for the hand's orientation to catch up."""
TIP_GAIN = 0.7
"""Fraction of the ring's measured error added to the hand's command after each sub-waypoint."""
MAX_TIP_CORRECTION = 0.03
"""Largest total correction (metres) of the hand's command during the tip."""
PIVOT_CLEARANCE = 0.0025
"""Gap (metres) between the hook's post-side face and the ring's pivot edge as it tips."""
PIVOT_SLIDE = 0.006
"""How far (metres) the pivot edge slides inwards along the arm over the last half of the tip."""
HANG_INSET = 0.006
"""How far (metres) the hanging ring is slid along the arm, past its tipping pose, towards the
post before release (success needs it at least 5 % of the arm's length in from the end)."""
HOME_HEIGHT = 1.15
"""Height of the grip site (metres) at which the hand turns back to top-down after the frame."""
TURN_BACK_YAW = np.pi
"""Yaw of the top-down hand the wrist turns back to after the frame (the measured choice)."""
TIP_ROLL = -0.3
"""Roll (radians) of the tool about the frame's arm, added in proportion over the tip. Tipping
the ring turns the hand through the Panda's wrist singularity (joint 6 near pi, joints 5 and 7
aligned); without a roll the wrist sometimes stays unflipped and joint 6 runs into its limit.
The roll leaves the final ring plane unchanged (it turns about the arm) and makes the wrist
flip through joint 5 the same way every time (see the README's expert table for the rates)."""


def _pose(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = position
    return pose


def _frame_rotation(x_axis: np.ndarray, z_axis: np.ndarray) -> np.ndarray:
    """The rotation with columns x, y = z cross x, z."""
    x = x_axis / np.linalg.norm(x_axis)
    z = z_axis / np.linalg.norm(z_axis)
    return np.column_stack([x, np.cross(z, x), z])


def grasp_across(direction: np.ndarray, reference_yaw: float) -> np.ndarray:
    """Top-down grip-site rotation whose fingers close along the horizontal ``direction``.

    The fingers close along the site's x axis, which heads ``yaw + pi/2`` for ``top_down(yaw)``:
    the site's x axis is set along ``direction``, sign included (the sign decides which way the
    hand points once the object is turned). ``reference_yaw`` only picks which of the equivalent
    yaws (2 pi apart) is returned, not the rotation.
    """
    heading = float(np.arctan2(direction[1], direction[0]))
    return top_down(nearest_yaw(heading - np.pi / 2, 2 * np.pi, reference_yaw))


def _servo(
    ctx: ScriptContext,
    point: Callable[[], np.ndarray],
    target: np.ndarray,
    rotation: np.ndarray,
    *,
    iterations: int = 8,
    tolerance: float = 0.0015,
    max_correction: float = 0.04,
    settle: int = 15,
) -> Iterator[Waypoint]:
    """:func:`~kdpe_gym.manipulation.datasets.experts.motions.servo_point` for a point of the frame
    or the
    tool (its tip, its ring), to within ``tolerance`` in all three axes, in slower and tighter
    steps than the default. A correction continues the move before it, so an operator does not
    hesitate before it."""
    yield from servo_point(
        ctx,
        point,
        target,
        rotation,
        lambda error: bool(np.linalg.norm(error) < tolerance),
        iterations=iterations,
        max_correction=max_correction,
        tolerance=0.003,
        speed=0.4,
        settle=settle,
        hesitate=False,
    )


def script(ctx: ScriptContext) -> Iterator[Waypoint]:
    """Waypoints that insert the frame and hang the tool (see the module docstring)."""
    strategy = ctx.choose_strategy(3)
    arm = ARM_DIRECTION
    yield Waypoint(ctx.follower.position.copy(), ctx.follower.rotation.copy(), OPEN, hold=5)
    yield from _insert_frame(ctx, arm)
    yield from _hang_tool(ctx, carry=0.16 if strategy == 2 else 0.10)


def _site(ctx: ScriptContext, name: str) -> np.ndarray:
    sim = ctx.env.sim
    return np.array(sim.data.site_xpos[sim.model.site_name2id(name)], dtype=np.float64)


def _geom(ctx: ScriptContext, name: str) -> np.ndarray:
    sim = ctx.env.sim
    return np.array(sim.data.geom_xpos[sim.model.geom_name2id(name)], dtype=np.float64)


def _hole_top(ctx: ScriptContext) -> np.ndarray:
    """Centre of the stand's square hole at its top (between the four thin walls)."""
    sim = ctx.env.sim
    walls = []
    for i in range(4):
        gid = sim.model.geom_name2id(f"stand_wall{i}")
        top = np.array([0.0, 0.0, sim.model.geom_size[gid][2]])
        walls.append(np.array(sim.data.geom_xpos[gid]) + top)
    return np.mean(walls, axis=0)


def _in_hand(ctx: ScriptContext, name: str) -> np.ndarray:
    """The held object ``name``'s pose in the grip-site frame (4x4)."""
    hand_pos, hand_rot = ctx.env.eef_pose()
    obj_pos, obj_rot = ctx.env.object_poses()[name]
    return np.linalg.inv(_pose(hand_rot, hand_pos)) @ _pose(obj_rot, obj_pos)


def _hand_for(object_pose: np.ndarray, in_hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    hand = object_pose @ np.linalg.inv(in_hand)
    return hand[:3, 3].copy(), hand[:3, :3].copy()


def _insert_frame(ctx: ScriptContext, arm: np.ndarray) -> Iterator[Waypoint]:
    """Grasp the frame by its grip, turn it upright with its arm along ``arm``, insert it."""
    env = ctx.env
    _, frame_rot = env.object_poses()["frame"]
    # The fingers close across the grip along the frame's x axis; with the site's x axis along
    # minus the frame's x, the upright frame is held with the hand pointing along frame y.
    grasp_rot = grasp_across(frame_rot[:, 0], 0.0)
    yield from pick(
        ctx,
        lambda: _geom(ctx, "frame_grip_frame"),
        grasp_rot,
        approach_height=0.10,
        lift_height=0.12,
    )
    in_hand = _in_hand(ctx, "frame")
    frame_pos, frame_rot = env.object_poses()["frame"]
    tip_local = frame_rot.T @ (_site(ctx, "frame_tip_site") - frame_pos)
    upright = _frame_rotation(-arm, UP)  # the arm extends along the frame's -x
    hole = _hole_top(ctx)

    def hand_with_tip_at(tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _hand_for(_pose(upright, tip - upright @ tip_local), in_hand)

    # Turn upright high above the table (the tip hangs 0.19 m below the grip), then go over
    # the hole.
    above_pos, above_rot = hand_with_tip_at(hole + np.array([0.0, 0.0, TIP_ABOVE_HOLE + 0.05]))
    here = ctx.follower.position.copy()
    rise = np.array([here[0], here[1], max(here[2], above_pos[2])])
    yield Waypoint(rise, ctx.follower.rotation.copy(), CLOSED, tolerance=0.03, settle=10)
    mid = 0.5 * (rise + above_pos)
    yield Waypoint(mid, above_rot, CLOSED, tolerance=0.03, settle=10)
    yield Waypoint(above_pos, above_rot, CLOSED, tolerance=0.01, speed=0.7, settle=30)
    tip = lambda: _site(ctx, "frame_tip_site")  # noqa: E731
    entry = hole + np.array([0.0, 0.0, TIP_ABOVE_HOLE])
    pos, rot = hand_with_tip_at(entry)
    yield Waypoint(pos, rot, CLOSED, tolerance=0.005, speed=0.5, steady=True, settle=30)
    yield from _servo(ctx, tip, entry, rot)
    # Down into the hole in short steps, re-centring the tip over the hole on the way.
    for depth in (0.0, -0.03):
        goal = hole + np.array([0.0, 0.0, depth])
        yield Waypoint(
            ctx.follower.position + goal - tip(),
            rot,
            CLOSED,
            tolerance=0.004,
            speed=0.3,
            steady=True,
            settle=25,
        )
        yield from _servo(ctx, tip, goal, rot, iterations=4, tolerance=0.002)
    down = ctx.follower.position + np.array([0.0, 0.0, -(TIP_DEPTH - 0.03)])
    yield Waypoint(down, rot, CLOSED, tolerance=0.006, speed=0.5, steady=True, settle=40)
    yield Waypoint(down, rot, OPEN, hold=12, steady=True)
    # Back out along the hand's pointing axis, rise, then turn back to a top-down hand, clear
    # of the frame, before heading for the tool: a turn on the way would sweep the wrist
    # through the frame.
    back = down - 0.10 * rot[:, 2]
    yield Waypoint(back, rot, OPEN, tolerance=0.02, speed=0.6, steady=True, settle=10)
    back[2] = max(back[2] + 0.06, HOME_HEIGHT)
    yield Waypoint(back, rot, OPEN, tolerance=0.03, settle=5)
    yield Waypoint(back, top_down(TURN_BACK_YAW), OPEN, tolerance=0.03, settle=10)


def _hang_tool(ctx: ScriptContext, carry: float) -> Iterator[Waypoint]:
    """Grasp the tool by its grip, put its ring around the hook and tip it onto the arm."""
    env = ctx.env
    _, tool_rot = env.object_poses()["tool"]
    # The fingers close across the grip, the site's x axis along the tool's y axis.
    grasp_rot = grasp_across(tool_rot[:, 1], TURN_BACK_YAW)
    yield from pick(
        ctx,
        lambda: env.object_poses()["tool"][0],
        grasp_rot,
        approach_height=0.10,
        lift_height=0.08,
    )
    in_hand = _in_hand(ctx, "tool")
    tool_pos, tool_rot = env.object_poses()["tool"]
    ring_local = tool_rot.T @ (_site(ctx, "tool_hole1_center") - tool_pos)
    end = _site(ctx, "frame_hang_site")
    corner = _site(ctx, "frame_intersection_site")
    along = (end - corner) * np.array([1.0, 1.0, 0.0])
    along /= np.linalg.norm(along)
    hook = _geom(ctx, "frame_hook_frame")
    arm_z = float(_geom(ctx, "frame_horizontal_frame")[2])
    lateral = np.cross(UP, along)

    def tool_pose(theta: float, ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # theta = 0: flat; theta = pi/2: the ring's axis along the arm. The handle stays
        # sideways (along ``lateral``) and swings down about the arm once released.
        z_axis = np.sin(theta) * along + np.cos(theta) * UP
        roll = axis_angle_to_matrix(along * TIP_ROLL * theta / (0.5 * np.pi))
        rotation = roll @ np.column_stack([lateral, np.cross(z_axis, lateral), z_axis])
        return _hand_for(_pose(rotation, ring - rotation @ ring_local), in_hand)

    def ring_point(s: float, z: float) -> np.ndarray:
        """A point ``s`` along the arm from the hook's centre, ``z`` above the arm's axis."""
        return np.array([hook[0], hook[1], arm_z]) + s * along + z * UP

    ring = lambda: _site(ctx, "tool_hole1_center")  # noqa: E731
    rest = ARM_HALF + RING_HALF_HEIGHT + 0.003
    high = ring_point(0.0, rest + carry)
    pos, rot = tool_pose(0.0, high)
    yield Waypoint(
        np.array([*ctx.follower.position[:2], pos[2]]), rot, CLOSED, tolerance=0.03, settle=10
    )
    yield Waypoint(pos, rot, CLOSED, tolerance=0.01, speed=0.8, settle=20)
    over = ring_point(0.0, rest + 0.03)
    pos, rot = tool_pose(0.0, over)
    yield Waypoint(pos, rot, CLOSED, tolerance=0.005, speed=0.5, steady=True, settle=30)
    yield from _servo(ctx, ring, over, rot, tolerance=0.0015)
    correction = ctx.follower.position - pos
    # Down around the hook, its post-side inner edge just clear of the hook, then tip the ring
    # about that edge (post side up) until it hangs on the arm. Pivoting this far out lets the
    # ring's far side swing down past the end of the arm instead of catching on it; over the
    # last half of the tip the pivot slides inwards along the arm, clear of the hook.
    edge_s = -(ARM_HALF + PIVOT_CLEARANCE)
    pos, rot = tool_pose(0.0, ring_point(edge_s + RING_INNER, rest))
    yield Waypoint(pos + correction, rot, CLOSED, tolerance=0.004, speed=0.3, steady=True)
    for k in range(1, TIP_STEPS + 1):
        theta = 0.5 * np.pi * k / TIP_STEPS
        late = np.clip(2.0 * k / TIP_STEPS - 1.0, 0.0, 1.0)
        pivot_s = edge_s - PIVOT_SLIDE * late
        pivot_z = ARM_HALF + 0.001 + (rest - ARM_HALF - 0.001) * np.cos(theta)
        centre = ring_point(
            pivot_s + RING_INNER * np.cos(theta), pivot_z - RING_INNER * np.sin(theta)
        )
        pos, rot = tool_pose(theta, centre)
        yield Waypoint(
            pos + correction,
            rot,
            CLOSED,
            hold=TIP_HOLD,
            tolerance=0.005,
            speed=0.4,
            steady=True,
            settle=10,
            hesitate=k == 1,
        )
        # The hand's orientation lags, and 0.1 m from the grip a few degrees move the ring by
        # centimetres: fold the ring's measured error into the next sub-waypoint.
        correction = correction + TIP_GAIN * (centre - ring())
        correction *= min(1.0, MAX_TIP_CORRECTION / max(float(np.linalg.norm(correction)), 1e-9))
    # The tipped ring lags the hand sideways and outwards: servo its centre onto the arm,
    # slid inwards (towards the post) past the hook, before letting go.
    hang = ring_point(edge_s - PIVOT_SLIDE - HANG_INSET, ARM_HALF + 0.001 - RING_INNER)
    yield from _servo(ctx, ring, hang, rot, iterations=5, tolerance=0.002)
    yield Waypoint(ctx.follower.position.copy(), rot, OPEN, hold=15, steady=True)
    back = ctx.follower.position - 0.08 * rot[:, 2]
    yield Waypoint(back, rot, OPEN, tolerance=0.02, speed=0.6, steady=True, settle=10)
    yield Waypoint(back + np.array([0.0, 0.0, 0.06]), rot, OPEN, tolerance=0.03, settle=5)
