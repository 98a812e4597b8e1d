"""Executing one grasp in the scene: pre-grasp, collision check, approach, close, lift, hold.

Sequence (:func:`execute_grasp`), with the object at rest where it settled:

1. **Pre-grasp and approach, checked.** The open hand (pads :math:`w` apart, the action's width)
   is put at the pre-grasp pose, :data:`PREGRASP_DISTANCE` (10 cm) back along the approach axis,
   and moved in a straight line to the grasp pose in 5 mm steps. If at any of these poses a hand
   geom penetrates the object or the table deeper than :data:`COLLISION_TOLERANCE` (1 mm, by
   MuJoCo's collision detection), the outcome is ``collision`` and nothing is simulated. The
   approach is collision-free and the object at rest, so the hand is then placed at the grasp
   pose directly (simulating the free-space motion would change nothing).
2. **Close** with the force-limited actuator (fully shut target) until the fingers stop (the
   actuated joint slower than the hand's ``still_speed``, ≈ 1 mm/s of pad travel: 0.02 rad/s
   on the 2F-85, 1 mm/s on the Panda, for 40 ms) or 1.5 s pass. If the object does not touch
   both finger linkages then, the outcome is ``missed``.
3. **Lift** the hand :data:`LIFT_HEIGHT` (15 cm) straight up in 1 s (minimum-jerk profile),
   the actuator still closing.
4. **Hold** for :data:`HOLD_TIME` (5 s) of simulated time. If the object leaves both fingers
   (it fell) the hold ends there.
5. **Outcome.** ``success`` when the object's lowest point is at least :data:`SUCCESS_CLEARANCE`
   (10 cm) above the table and it touches both fingers at the end; otherwise ``slipped``.
   ``unstable`` whenever the simulation produces NaN, a MuJoCo instability warning, or an
   object speed above 5 m/s.

Reported with the outcome: ``lift_height`` (object centre-of-mass rise, metres),
``clearance`` (its lowest point above the table at the end), ``hold_time`` (seconds of the hold
phase during which it stayed between the fingers), the squeezing angle reached and the
simulated seconds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Literal

import mujoco
import numpy as np

from kdpe_gym.grasping.gripper import ROBOTIQ_85, Hand
from kdpe_gym.grasping.scene import TABLE_TOP, GraspScene

Outcome = Literal["success", "collision", "missed", "slipped", "unstable"]
OUTCOMES: tuple[Outcome, ...] = ("success", "collision", "missed", "slipped", "unstable")
"""Every outcome a grasp can have."""

PREGRASP_DISTANCE = 0.10
"""Pre-grasp offset back along the approach axis (metres)."""
APPROACH_STEP = 0.005
"""Spacing of the checked poses along the approach (metres)."""
COLLISION_TOLERANCE = 0.001
"""Penetration depth (metres) beyond which the open hand collides."""
LIFT_HEIGHT = 0.15
"""How far the hand is lifted (metres)."""
LIFT_TIME = 1.0
"""Duration of the lift (seconds)."""
HOLD_TIME = 5.0
"""Duration of the hold (simulated seconds)."""
SUCCESS_CLEARANCE = 0.10
"""Least height of the object's lowest point above the table at the end, for success (m)."""
MAX_CLOSE_TIME = 1.5
"""Longest closing phase (seconds)."""
_UNSTABLE_SPEED = 5.0
_INSTABILITY = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)

FrameHook = Callable[[str], None]
"""Called with the phase name (``"approach"``, ``"close"``, ``"lift"``, ``"hold"``) at each
recorded instant; the env renders a video frame there."""


@dataclass(frozen=True)
class GraspResult:
    """What happened to one grasp (see the module docstring)."""

    outcome: Outcome
    lift_height: float = 0.0
    clearance: float = 0.0
    hold_time: float = 0.0
    closed_angle: float = 0.0
    sim_time: float = 0.0
    penetration_object: float = 0.0
    penetration_table: float = 0.0
    detail: str = ""

    @property
    def is_success(self) -> bool:
        """Whether the outcome is ``success``."""
        return self.outcome == "success"

    def as_info(self) -> dict[str, object]:
        """The fields as plain Python values (for ``info``)."""
        out = asdict(self)
        out["is_success"] = self.is_success
        return out


def palm_position(
    centre: np.ndarray, rotation: np.ndarray, width: float, hand: Hand = ROBOTIQ_85
) -> np.ndarray:
    """Hand-base position that puts the pads' centre at ``centre`` when opened to ``width``."""
    depth = hand.kinematics.pad_depth_for_width(width)
    return np.asarray(centre, dtype=np.float64) - rotation[:, 0] * depth


def check_approach(
    scene: GraspScene, centre: np.ndarray, rotation: np.ndarray, width: float
) -> tuple[bool, float, float]:
    """(collision-free, deepest object penetration, deepest table penetration) of the open
    hand along the straight approach from the pre-grasp pose to the grasp pose."""
    angle = scene.hand.kinematics.control_for_width(width)
    palm = palm_position(centre, rotation, width, scene.hand)
    approach = rotation[:, 0]
    steps = round(PREGRASP_DISTANCE / APPROACH_STEP)
    worst_obj = worst_tab = 0.0
    saved_qpos = scene.data.qpos.copy()
    for k in range(steps, -1, -1):
        scene.place_hand(palm - approach * (k * APPROACH_STEP), rotation, angle)
        p_obj, p_tab = scene.hand_penetrations()
        worst_obj, worst_tab = max(worst_obj, p_obj), max(worst_tab, p_tab)
    scene.data.qpos[:] = saved_qpos
    free = worst_obj <= COLLISION_TOLERANCE and worst_tab <= COLLISION_TOLERANCE
    return free, worst_obj, worst_tab


def _min_jerk(s: float) -> float:
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def execute_grasp(
    scene: GraspScene,
    centre: np.ndarray,
    rotation: np.ndarray,
    width: float,
    *,
    frame_hook: FrameHook | None = None,
    frame_every: float = 0.04,
    hold_time: float = HOLD_TIME,
) -> GraspResult:
    """Run one grasp on a settled scene (see the module docstring) and classify it.

    Args:
        scene: a scene after :meth:`~GraspScene.settle`.
        centre: grasp centre (3,), world frame.
        rotation: world-from-hand rotation (3, 3), columns approach, closing, hand axis.
        width: opening of the pads before closing (metres).
        frame_hook: called every ``frame_every`` simulated seconds (and at approach poses).
        hold_time: seconds of the hold phase.
    """
    m, d = scene.model, scene.data
    rotation = np.asarray(rotation, dtype=np.float64)
    kinematics = scene.hand.kinematics
    free, p_obj, p_tab = check_approach(scene, centre, rotation, width)
    angle = kinematics.control_for_width(width)
    palm = palm_position(centre, rotation, width, scene.hand)
    if frame_hook is not None:
        approach = rotation[:, 0]
        for k in range(10, -1, -1):
            scene.place_hand(palm - approach * (k * PREGRASP_DISTANCE / 10), rotation, angle)
            mujoco.mj_forward(m, d)
            frame_hook("approach")
    if not free:
        which = "object" if p_obj > COLLISION_TOLERANCE else "table"
        scene.place_hand(palm - rotation[:, 0] * PREGRASP_DISTANCE, rotation, angle)
        mujoco.mj_forward(m, d)
        return GraspResult(
            "collision",
            penetration_object=p_obj,
            penetration_table=p_tab,
            detail=f"open hand penetrates the {which} on the approach",
        )
    scene.place_hand(palm, rotation, angle)
    mujoco.mj_forward(m, d)
    for w in _INSTABILITY:
        d.warning[w].number = 0
    z0 = float(d.subtree_com[scene.object_body][2])
    dt = m.opt.timestep
    every = max(1, round(frame_every / dt))
    t0 = d.time
    step_count = 0

    def step() -> str | None:
        nonlocal step_count
        mujoco.mj_step(m, d)
        step_count += 1
        if frame_hook is not None and step_count % every == 0:
            frame_hook(phase)
        if step_count % 10 == 0:
            if not np.all(np.isfinite(d.qpos)) or any(d.warning[w].number for w in _INSTABILITY):
                return "the simulation became unstable (NaN or MuJoCo warning)"
            if scene.object_speed()[0] > _UNSTABLE_SPEED:
                return "the object was flung faster than 5 m/s"
        return None

    def unstable(why: str) -> GraspResult:
        return GraspResult("unstable", sim_time=d.time - t0, detail=why)

    # close
    phase = "close"
    d.ctrl[0] = kinematics.closed_control
    still = 0
    min_steps = round(0.1 / dt)
    for i in range(round(MAX_CLOSE_TIME / dt)):
        why = step()
        if why:
            return unstable(why)
        speed = abs(float(d.qvel[scene.finger_dof[0]]))
        still = still + 1 if speed < kinematics.still_speed else 0
        if i >= min_steps and still >= round(0.04 / dt):
            break
    closed = scene.finger_angle()
    left, right = scene.finger_contacts()
    if not (left and right):
        return GraspResult(
            "missed",
            closed_angle=closed,
            sim_time=d.time - t0,
            detail="nothing between the fingers after closing",
        )
    # lift
    phase = "lift"
    start = d.mocap_pos[scene.mocap].copy()
    lift_steps = round(LIFT_TIME / dt)
    for i in range(1, lift_steps + 1):
        d.mocap_pos[scene.mocap] = start + np.array(
            [0.0, 0.0, LIFT_HEIGHT * _min_jerk(i / lift_steps)]
        )
        why = step()
        if why:
            return unstable(why)
    # hold
    phase = "hold"
    held = 0.0
    hold_steps = round(hold_time / dt)
    dropped = False
    for i in range(1, hold_steps + 1):
        why = step()
        if why:
            return unstable(why)
        if i % 25 == 0:
            left, right = scene.finger_contacts()
            if not (left and right):
                dropped = True
                break
            held = i * dt
    if not dropped:
        held = hold_steps * dt
    lift_height = float(d.subtree_com[scene.object_body][2]) - z0
    clearance = scene.object_lowest_z() - TABLE_TOP
    left, right = scene.finger_contacts()
    ok = (not dropped) and left and right and clearance >= SUCCESS_CLEARANCE
    return GraspResult(
        "success" if ok else "slipped",
        lift_height=lift_height,
        clearance=clearance,
        hold_time=held,
        closed_angle=closed,
        sim_time=d.time - t0,
        detail="" if ok else "the object did not stay lifted between the fingers",
    )
