"""Motion primitives shared by the task scripts: top-down grasps, transports, detours.

Each primitive is a generator of :class:`Waypoint` s reading the simulator when it resumes, so
a script can react to where an object actually ended up (e.g. in the hand after a grasp).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from kdpe_gym.manipulation.datasets.experts.operators import Operator
from kdpe_gym.manipulation.datasets.experts.waypoints import (
    CLOSED,
    OPEN,
    Waypoint,
    WaypointFollower,
)

# The grip site's rotation pointing straight down with yaw 0 (robosuite's Panda at reset):
# site x = world y, site y = world x, site z = -world z.
_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the world z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def top_down(yaw: float) -> np.ndarray:
    """The grip-site rotation pointing down, turned by ``yaw`` about world z."""
    return rot_z(yaw) @ _DOWN


def yaw_of(rotation: np.ndarray) -> float:
    """Heading of a rotation's x axis in the horizontal plane, radians."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def nearest_yaw(yaw: float, period: float, reference: float = 0.0) -> float:
    """The angle ``yaw + k * period`` closest to ``reference`` (symmetric grasps)."""
    k = np.round((reference - yaw) / period)
    return float(yaw + k * period)


@dataclass
class ScriptContext:
    """What a task script sees: the env (privileged state), operator, generator, follower."""

    env: Any
    operator: Operator
    rng: np.random.Generator
    follower: WaypointFollower

    def choose_strategy(self, count: int) -> int:
        """Draw one of ``count`` approach strategies with the operator's weights."""
        return int(self.rng.choice(count, p=self.operator.strategy_probabilities(count)))

    def aim(self, position: np.ndarray, *, horizontal_only: bool = True) -> np.ndarray:
        """``position`` with the operator's aim error added (xy only by default)."""
        err = self.rng.normal(0.0, self.operator.position_error, 3)
        if horizontal_only:
            err[2] = 0.0
        return np.asarray(position, dtype=np.float64) + err

    def eef_position(self) -> np.ndarray:
        """The grip site's current world position."""
        return self.env.eef_pose()[0]


def transport(
    ctx: ScriptContext,
    target: np.ndarray,
    rotation: np.ndarray,
    gripper: float,
    *,
    lift_to: float | None = None,
    tolerance: float = 0.015,
    speed: float = 1.0,
) -> Iterator[Waypoint]:
    """Move to ``target`` (optionally rising to height ``lift_to`` first), with a detour
    via-point when the operator takes one."""
    start = ctx.follower.position.copy()
    if lift_to is not None and start[2] < lift_to:
        start = np.array([start[0], start[1], lift_to])
        yield Waypoint(
            start, ctx.follower.rotation.copy(), gripper, tolerance=0.03, settle=5, speed=speed
        )
    op = ctx.operator
    if op.detour_prob > 0 and ctx.rng.random() < op.detour_prob:
        mid = 0.5 * (start + np.asarray(target))
        offset = ctx.rng.normal(0.0, 1.0, 3)
        offset[2] = abs(offset[2])
        offset *= op.detour_size / max(np.linalg.norm(offset), 1e-9)
        via = mid + offset
        via[2] = max(via[2], target[2], start[2])
        yield Waypoint(via, rotation, gripper, tolerance=0.04, settle=5, speed=speed)
    yield Waypoint(
        np.asarray(target, dtype=np.float64), rotation, gripper, tolerance=tolerance, speed=speed
    )


def pick(
    ctx: ScriptContext,
    grasp_position: Callable[[], np.ndarray],
    rotation: np.ndarray,
    *,
    approach_height: float = 0.10,
    lift_height: float = 0.10,
    close_steps: int = 10,
) -> Iterator[Waypoint]:
    """Top-down pick: above the object, (maybe a missed first try), down, close, up.

    ``grasp_position`` is re-read before each attempt, so a bumped object is followed.
    """
    above = np.array([0.0, 0.0, approach_height])
    aim_error = ctx.aim(np.zeros(3))
    target = grasp_position() + aim_error
    yield from transport(ctx, target + above, rotation, OPEN, tolerance=0.02)
    # Objects may still be settling at reset: look again before going down.
    target = grasp_position() + aim_error
    yield Waypoint(target + above, rotation, OPEN, tolerance=0.02, settle=5)
    if ctx.operator.regrasp_prob > 0 and ctx.rng.random() < ctx.operator.regrasp_prob:
        # A misjudged first attempt: down beside the object, close on nothing, open, back up.
        miss = target.copy()
        direction = ctx.rng.normal(0.0, 1.0, 2)
        miss[:2] += 0.025 * direction / max(np.linalg.norm(direction), 1e-9)
        miss[2] += 0.03
        yield Waypoint(miss, rotation, OPEN, tolerance=0.015, speed=0.6)
        yield Waypoint(miss, rotation, CLOSED, hold=close_steps)
        yield Waypoint(miss, rotation, OPEN, hold=6)
        target = grasp_position() + aim_error
        yield Waypoint(target + above, rotation, OPEN, tolerance=0.02)
    yield Waypoint(target, rotation, OPEN, tolerance=0.008, speed=0.6, steady=True, settle=30)
    yield Waypoint(target, rotation, CLOSED, hold=close_steps, steady=True)
    yield Waypoint(
        target + np.array([0.0, 0.0, lift_height]), rotation, CLOSED, tolerance=0.03, speed=0.8
    )


MAX_SERVO_CORRECTION = 0.05
"""Largest total shift (metres) :func:`servo_object` applies to the hand's command."""


def servo_point(
    ctx: ScriptContext,
    point: Callable[[], np.ndarray],
    target: np.ndarray,
    rotation: np.ndarray,
    reached: Callable[[np.ndarray], bool],
    *,
    iterations: int = 8,
    max_correction: float = MAX_SERVO_CORRECTION,
    tolerance: float = 0.004,
    speed: float = 0.5,
    settle: int = 15,
    hesitate: bool = True,
) -> Iterator[Waypoint]:
    """Shift the commanded hand until ``point()`` (a point of the held object) is at ``target``,
    i.e. until ``reached(target - point())``.

    A loaded arm sags and lags under OSC, so the hand's command is corrected by the object's
    measured error (an integral action) rather than trusted open-loop. Correcting stops once
    the total shift would exceed ``max_correction``: the object is not following the hand.
    ``tolerance``, ``speed``, ``settle`` and ``hesitate`` are those of each correcting waypoint.
    """
    start = ctx.follower.position.copy()
    for _ in range(iterations):
        error = np.asarray(target) - point()
        if reached(error):
            return
        if np.linalg.norm(ctx.follower.position + error - start) > max_correction:
            return  # the object is not following the hand (dropped): stop correcting
        yield Waypoint(
            ctx.follower.position + error,
            rotation,
            CLOSED,
            tolerance=tolerance,
            speed=speed,
            steady=True,
            settle=settle,
            hesitate=hesitate,
        )


def servo_object(
    ctx: ScriptContext,
    name: str,
    target: np.ndarray,
    rotation: np.ndarray,
    *,
    iterations: int = 8,
    xy_tolerance: float = 0.003,
    z_tolerance: float = 0.01,
) -> Iterator[Waypoint]:
    """Shift the commanded hand until the held object ``name``'s centre is at ``target``
    (within ``xy_tolerance`` horizontally and ``z_tolerance`` vertically)."""

    def reached(error: np.ndarray) -> bool:
        return bool(np.linalg.norm(error[:2]) < xy_tolerance and abs(error[2]) < z_tolerance)

    yield from servo_point(
        ctx,
        lambda: ctx.env.object_poses()[name][0],
        target,
        rotation,
        reached,
        iterations=iterations,
    )


def place_on(
    ctx: ScriptContext,
    name: str,
    target: Callable[[], np.ndarray],
    rotation: np.ndarray,
    *,
    carry_height: float,
    hover: float = 0.04,
    release_drop: float = 0.005,
    speed: float = 1.0,
) -> Iterator[Waypoint]:
    """Carry the held object ``name`` over ``target()`` (its centre's goal), lower it, let go.

    The hand is moved by the object's offset in the hand, measured after the grasp; ``speed``
    scales the transport (slow for objects that swing in the grasp).
    """
    offset = ctx.env.object_poses()[name][0] - ctx.env.eef_pose()[0]
    goal = ctx.aim(target())
    above = goal + np.array([0.0, 0.0, hover])
    carry = np.array([above[0], above[1], max(carry_height, above[2])]) - offset
    yield from transport(ctx, carry, rotation, CLOSED, lift_to=carry[2], speed=speed)
    yield Waypoint(above - offset, rotation, CLOSED, tolerance=0.01, speed=0.6, settle=20)
    yield from servo_object(ctx, name, above, rotation)
    down = ctx.follower.position.copy()
    down[2] -= hover - release_drop
    yield Waypoint(down, rotation, CLOSED, tolerance=0.008, speed=0.4, steady=True, settle=20)
    yield Waypoint(down, rotation, OPEN, hold=8, steady=True, settle=0)
    yield Waypoint(down + np.array([0.0, 0.0, 0.08]), rotation, OPEN, tolerance=0.03, settle=5)


def clear_grasp_yaw(env: Any, held: str, obstacles: Iterable[str]) -> float:
    """The top-down grasp heading of the box ``held`` (one of its two face pairs) whose finger
    closing line passes farthest from the centres of the ``obstacles`` (other objects)."""
    poses = env.object_poses()
    centre, rot = poses[held]
    base = nearest_yaw(yaw_of(rot), np.pi / 2)
    others = [poses[name][0][:2] - centre[:2] for name in obstacles if name != held]

    def clearance(yaw: float) -> float:
        closing = top_down(yaw)[:2, 0]  # the fingers close along the grip site's x axis
        return min(abs(closing[0] * o[1] - closing[1] * o[0]) for o in others)

    candidates = (base, base + (np.pi / 2 if base < 0 else -np.pi / 2))
    return max(candidates, key=clearance)
