"""The grasping scene in MuJoCo: a table, one free object, a floating hand; dropping, settling.

MJCF (:func:`scene_xml`)
    A 1 m × 1 m table whose top is at ``z =`` :data:`TABLE_TOP` (geom group 0), the object as one
    free body with one mesh geom per convex part (group 1; mass from the model's density and the
    parts' volumes), and a hand of :mod:`kdpe_gym.grasping.gripper` (group 2; the 2F-85
    unless another :class:`~kdpe_gym.grasping.gripper.Hand` is given) welded to a mocap
    body. Collision filtering: hand–object, hand–table and object–table collide; the hand's own
    links do not collide with each other.
Physics (:class:`Physics`)
    2 ms steps, implicit-fast integration, **elliptic** friction cones with ``impratio`` 10
    (Menagerie's 2F-85; robosuite's scenes use 20), pads with ``condim`` 4 and sliding friction
    1.0, object friction 0.8 (MuJoCo takes the larger of two geoms' coefficients, so the pads
    grip with 1.0), stiff contacts (``solref`` 4 ms, critically damped).
Episode start (:meth:`GraspScene.drop`, :meth:`GraspScene.settle`)
    The object is placed in the view's orientation with its lowest point 3 mm above the table
    centre, the hand parked 1 m above, and the simulation runs until the object rests (speeds
    below 2 mm/s and 0.02 rad/s) or 1.5 s of simulated time have passed; its velocity is then
    zeroed. The object–table contact has rolling friction (``condim`` 6, 0.5 mm), so round
    objects lying on their side roll to a stop instead of rolling on forever. MuJoCo is
    deterministic, so the same model and view settle bit for bit the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from kdpe_gym.grasping.gripper import CLOSED_ANGLE, ROBOTIQ_85, Hand
from kdpe_gym.grasping.objects import ObjectModel

TABLE_TOP = 0.8
"""Height of the table's top surface (metres, world frame)."""

TABLE_HALF_SIZE = (0.5, 0.5, 0.025)
"""Half sizes of the table box (metres)."""

PARK_POSITION = np.array([0.0, 0.0, TABLE_TOP + 1.0])
"""Where the hand waits, palm down, while the object settles and the camera looks."""

GROUP_TABLE, GROUP_OBJECT, GROUP_HAND = 0, 1, 2

_MOUNT_QUAT = "0.70710678 0 0.70710678 0"  # robosuite's native gripper frame → hand frame
_DOWN = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]).T  # approach -z


@dataclass(frozen=True)
class Physics:
    """Simulation options of the scene (see the module docstring for the defaults' reasons).

    Attributes:
        timestep: seconds per physics step.
        impratio: frictional-to-normal impedance ratio (elliptic cones).
        pad_friction: sliding friction of the finger pads.
        object_friction: sliding friction of the object's geoms; ``None`` keeps the model's.
        table_friction: sliding friction of the table.
        grip_torque: force limit of the hand's closing actuator (N·m on the 2F-85's
            ``finger_joint``, N on the Panda's ``finger_joint1``); ``None``: the hand's own
            (:attr:`~kdpe_gym.grasping.gripper.Hand.force_limit`: 2.5 N·m, each 2F-85 pad
            pressing with ≈ 24 N, :data:`~kdpe_gym.grasping.gripper.GRIP_FORCE`; 40 N for
            the Panda, ≈ 23 N per pad).
        solver_iterations: MuJoCo's ``iterations``.
    """

    timestep: float = 0.002
    impratio: float = 10.0
    pad_friction: float = 1.0
    object_friction: float | None = None
    table_friction: float = 0.8
    grip_torque: float | None = None
    solver_iterations: int = 50


def _floats(values: np.ndarray) -> str:
    return " ".join(f"{x:.7g}" for x in np.asarray(values, dtype=np.float64).ravel())


def _ints(values: np.ndarray) -> str:
    return " ".join(map(str, np.asarray(values).ravel()))


def scene_xml(model: ObjectModel, physics: Physics = Physics(), hand: Hand = ROBOTIQ_85) -> str:
    """The scene's MJCF text for one object model and hand."""
    grip = hand.mjcf(physics.pad_friction)
    force = hand.force_limit if physics.grip_torque is None else physics.grip_torque
    friction = model.friction if physics.object_friction is None else physics.object_friction
    meshes = "".join(
        f'<mesh name="object_part{i}" vertex="{_floats(v)}" face="{_ints(f)}"/>'
        for i, (v, f) in enumerate(zip(model.parts_vertices, model.parts_faces, strict=True))
    )
    geoms = "".join(
        f'<geom name="object_part{i}" type="mesh" mesh="object_part{i}" group="{GROUP_OBJECT}" '
        f'density="{model.density:.6g}" contype="1" conaffinity="2" condim="3" '
        f'friction="{friction:.6g} 0.005 0.0001" rgba="0.85 0.45 0.2 1"/>'
        for i in range(len(model.parts_vertices))
    )
    tx, ty, tz = TABLE_HALF_SIZE
    return f"""<mujoco model="grasp_partial_view">
  <compiler angle="radian" meshdir="{grip.meshdir}"/>
  <option timestep="{physics.timestep}" integrator="implicitfast" cone="elliptic"
          impratio="{physics.impratio}" iterations="{physics.solver_iterations}"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality offsamples="0" shadowsize="0"/>
  </visual>
  <default><geom solref="0.004 1" solimp="0.95 0.99 0.001"/></default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.55 0.5 0.45" rgb2="0.6 0.55 0.5"
             width="64" height="64"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
    {grip.assets}{meshes}
  </asset>
  <worldbody>
    <light pos="0.4 -0.4 2.2" dir="-0.3 0.3 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <light pos="-0.5 0.5 2.0" dir="0.3 -0.3 -1" directional="true" diffuse="0.3 0.3 0.3"/>
    <geom name="table" type="box" size="{tx} {ty} {tz}" pos="0 0 {TABLE_TOP - tz}"
          group="{GROUP_TABLE}" contype="1" conaffinity="3" material="table" condim="6"
          friction="{physics.table_friction} 0.005 0.0005"/>
    <camera name="depth_camera" pos="0 -0.5 1.2" mode="fixed"/>
    <camera name="render_camera" pos="0 -0.5 1.2" mode="fixed"/>
    <body name="object" pos="0 0 {TABLE_TOP + 0.1}">
      <freejoint name="object_joint"/>
      {geoms}
    </body>
    <body name="hand_target" mocap="true" pos="{_floats(PARK_POSITION)}"/>
    <body name="hand" pos="{_floats(PARK_POSITION)}" gravcomp="1">
      <freejoint name="hand_joint"/>
      <body name="gripper_mount" quat="{_MOUNT_QUAT}" gravcomp="1">{grip.body}</body>
    </body>
  </worldbody>
  <equality>
    <weld body1="hand_target" body2="hand" solref="0.002 1" solimp="0.99 0.999 0.001"/>
    {grip.equality}
  </equality>
  <actuator>{grip.actuator.format(force=force)}</actuator>
</mujoco>"""


def rotation_to_quat(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a 3×3 rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
    return q


def quat_to_rotation(quat: np.ndarray) -> np.ndarray:
    """3×3 rotation of a MuJoCo quaternion (w, x, y, z)."""
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(quat, dtype=np.float64))
    return m.reshape(3, 3)


class GraspScene:
    """One compiled scene (table, object model, hand) and the operations on it.

    Args:
        model: the object (its parts in the object frame).
        physics: simulation options.
        hand: the floating hand (:data:`~kdpe_gym.grasping.gripper.ROBOTIQ_85` or
            :data:`~kdpe_gym.grasping.gripper.PANDA`).
    """

    def __init__(
        self, model: ObjectModel, physics: Physics = Physics(), hand: Hand = ROBOTIQ_85
    ) -> None:
        self.object_model = model
        self.physics = physics
        self.hand = hand
        self.model = mujoco.MjModel.from_xml_string(scene_xml(model, physics, hand))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.object_body = m.body("object").id
        self.hand_body = m.body("hand").id
        self.mocap = m.body("hand_target").mocapid[0]
        self.table_geom = m.geom("table").id
        self.object_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_bodyid[g] == self.object_body], dtype=np.int64
        )
        hand_bodies = {self.hand_body}
        for b in range(m.nbody):
            if m.body_parentid[b] in hand_bodies or m.body(b).name.startswith("gripper_"):
                hand_bodies.add(b)
        self.hand_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_bodyid[g] in hand_bodies], dtype=np.int64
        )
        names = [m.geom(int(g)).name for g in self.hand_geoms]
        missing = set(hand.left_geoms + hand.right_geoms + hand.pad_geoms) - set(names)
        if missing:
            raise ValueError(f"the {hand.label}'s MJCF has no geoms {sorted(missing)}")
        self.left_geoms = self.hand_geoms[[n in hand.left_geoms for n in names]]
        self.right_geoms = self.hand_geoms[[n in hand.right_geoms for n in names]]
        self.object_qpos = m.jnt_qposadr[m.joint("object_joint").id]
        self.object_dof = m.jnt_dofadr[m.joint("object_joint").id]
        self.hand_qpos = m.jnt_qposadr[m.joint("hand_joint").id]
        self.hand_dof = m.jnt_dofadr[m.joint("hand_joint").id]
        self.finger_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in hand.finger_joints])
        self.finger_dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in hand.finger_joints])
        self.object_vertices = model.vertices
        self.object_mass = float(m.body_subtreemass[self.object_body])
        self.settled_position = np.zeros(3)
        self.settled_rotation = np.eye(3)
        self.settle_time = 0.0

    # ------------------------------------------------------------------ object

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of the object frame in the world, now."""
        d = self.data
        return d.xpos[self.object_body].copy(), d.xmat[self.object_body].reshape(3, 3).copy()

    def object_to_world(self, points: np.ndarray) -> np.ndarray:
        """Object-frame points (N, 3) in the world frame at the object's current pose."""
        pos, rot = self.object_pose()
        return np.asarray(points, dtype=np.float64) @ rot.T + pos

    def object_lowest_z(self) -> float:
        """The lowest z of the object's vertices, now (world, metres)."""
        return float(self.object_to_world(self.object_vertices)[:, 2].min())

    def object_speed(self) -> tuple[float, float]:
        """(linear m/s, angular rad/s) speed of the object, now."""
        v = self.data.qvel[self.object_dof : self.object_dof + 6]
        return float(np.linalg.norm(v[:3])), float(np.linalg.norm(v[3:]))

    # ------------------------------------------------------------------ episode start

    def drop(self, rotation: np.ndarray) -> None:
        """Reset the simulation: the object in ``rotation`` just above the table, hand parked."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        rotation = np.asarray(rotation, dtype=np.float64)
        lowest = float((self.object_vertices @ rotation.T)[:, 2].min())
        d.qpos[self.object_qpos : self.object_qpos + 3] = [0.0, 0.0, TABLE_TOP - lowest + 0.003]
        d.qpos[self.object_qpos + 3 : self.object_qpos + 7] = rotation_to_quat(rotation)
        self.place_hand(PARK_POSITION, _DOWN, 0.0)
        mujoco.mj_forward(m, d)

    def settle(self, max_time: float = 1.5, check_every: int = 25) -> float:
        """Simulate until the object rests (or ``max_time``); zero its velocity; return the time."""
        m, d = self.model, self.data
        steps = round(max_time / m.opt.timestep)
        calm = 0
        for i in range(1, steps + 1):
            mujoco.mj_step(m, d)
            if i % check_every == 0:
                lin, ang = self.object_speed()
                calm = calm + 1 if (lin < 2e-3 and ang < 2e-2) else 0
                if calm >= 2:
                    break
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self.settled_position, self.settled_rotation = self.object_pose()
        self.settle_time = i * m.opt.timestep
        return self.settle_time

    # ------------------------------------------------------------------ hand

    def place_hand(self, palm_position: np.ndarray, rotation: np.ndarray, angle: float) -> None:
        """Put the hand (base at ``palm_position``, hand frame ``rotation``) with the actuated
        finger joint at ``angle`` (the hand's control units), at rest, and aim the mocap and the
        closing actuator there (no forward pass)."""
        d = self.data
        quat = rotation_to_quat(rotation)
        d.qpos[self.hand_qpos : self.hand_qpos + 3] = palm_position
        d.qpos[self.hand_qpos + 3 : self.hand_qpos + 7] = quat
        d.qvel[self.hand_dof : self.hand_dof + 6] = 0.0
        d.mocap_pos[self.mocap] = palm_position
        d.mocap_quat[self.mocap] = quat
        d.qpos[self.finger_qpos] = self.hand.finger_qpos(angle)
        d.qvel[self.finger_dof] = 0.0
        d.ctrl[0] = angle

    def hand_penetrations(self) -> tuple[float, float]:
        """Deepest penetration (metres, ≥ 0) of the hand into (object, table) at the current
        positions, by MuJoCo's collision detection (runs the position stage only)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        n = d.ncon
        if n == 0:
            return 0.0, 0.0
        g = d.contact.geom[:n]
        dist = d.contact.dist[:n]
        hand1 = np.isin(g[:, 0], self.hand_geoms)
        hand2 = np.isin(g[:, 1], self.hand_geoms)
        other = np.where(hand1, g[:, 1], g[:, 0])
        involved = hand1 ^ hand2
        obj = involved & np.isin(other, self.object_geoms)
        tab = involved & (other == self.table_geom)
        depth_obj = float(max(0.0, -dist[obj].min())) if obj.any() else 0.0
        depth_tab = float(max(0.0, -dist[tab].min())) if tab.any() else 0.0
        return depth_obj, depth_tab

    def finger_contacts(self) -> tuple[bool, bool]:
        """Whether the (left, right) finger linkage touches the object, now."""
        d = self.data
        n = d.ncon
        if n == 0:
            return False, False
        g = d.contact.geom[:n]
        obj = np.isin(g, self.object_geoms)
        pair_obj = obj[:, 0] | obj[:, 1]
        other = np.where(obj[:, 0], g[:, 1], g[:, 0])
        left = bool(np.any(pair_obj & np.isin(other, self.left_geoms)))
        right = bool(np.any(pair_obj & np.isin(other, self.right_geoms)))
        return left, right

    def finger_angle(self) -> float:
        """The actuated finger joint now (the 2F-85's ``finger_joint``: radians, 0 open,
        :data:`CLOSED_ANGLE` shut; the Panda's ``finger_joint1``: metres, 0.04 open, 0 shut)."""
        return float(self.data.qpos[self.finger_qpos[0]])


def measure_gripper_kinematics(
    angles: np.ndarray | None = None, hand: Hand = ROBOTIQ_85
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(controls, pad-face distance, pad-centre depth in front of the hand base) by forward
    kinematics of the hand in a scene, at ``angles`` (default: its table's controls); the
    tables of :attr:`~kdpe_gym.grasping.gripper.Hand.kinematics`."""
    from kdpe_gym.grasping.objects import box_model

    if angles is None:
        angles = np.asarray(hand.kinematics.controls)
    scene = GraspScene(box_model((0.02, 0.02, 0.02)), hand=hand)
    m, d = scene.model, scene.data
    left = m.geom(hand.pad_geoms[0]).id
    right = m.geom(hand.pad_geoms[1]).id
    pad_half_thickness = float(m.geom_size[left][1])
    widths, depths = [], []
    for a in angles:
        scene.place_hand(np.zeros(3), np.eye(3), float(a))
        mujoco.mj_kinematics(m, d)
        lp, rp = d.geom_xpos[left], d.geom_xpos[right]
        widths.append(float(np.linalg.norm(rp - lp)) - 2 * pad_half_thickness)
        depths.append(float((lp[0] + rp[0]) / 2))
    return np.asarray(angles), np.asarray(widths), np.asarray(depths)


def measure_hand_front(
    width: float, hand: Hand = ROBOTIQ_85, resolution: float = 0.0005
) -> tuple[float, float]:
    """(free depth of the closing region, fingertip overshoot) of ``hand`` opened to ``width``,
    by ray casts from in front of the hand toward its base, in metres.

    The planner models a hand as GPD's boxes (:class:`~kdpe_gym.grasping.gripper.HandGeometry`):
    between the pads, nothing of the hand within ``finger_depth`` behind the fingertips' front,
    and that front ``centre_from_tip()`` ahead of the pads' centre. This measures both on the
    compiled MJCF: the first value is the shortest distance, over the closing region
    (``|y| < width / 2``, ``|z| < finger_half_height``), from the modelled fingertip front back
    to the first hand surface (knuckles, links, palm); the second is how far the fingers'
    lanes reach in front of the modelled fingertip front (≤ 0 when the model is not short).
    A planner model holds when the first is ≥ ``finger_depth`` and the second ≈ 0.
    """
    from kdpe_gym.grasping.objects import box_model

    g = hand.geometry
    scene = GraspScene(box_model((0.02, 0.02, 0.02)), hand=hand)
    m, d = scene.model, scene.data
    rotation = np.eye(3)
    centre = PARK_POSITION.copy()
    depth = hand.kinematics.pad_depth_for_width(width)
    scene.place_hand(
        centre - rotation[:, 0] * depth, rotation, hand.kinematics.control_for_width(width)
    )
    mujoco.mj_kinematics(m, d)
    tip = g.centre_from_tip()
    start_x = 0.3  # well in front of any hand's fingertips
    hit = np.zeros(1, dtype=np.int32)
    hand_geoms = set(scene.hand_geoms.tolist())

    def front(y: float, z: float) -> float:
        """x (hand frame, from the grasp centre) of the first hand surface seen along -x."""
        start = centre + np.array([start_x, y, z])
        dist = mujoco.mj_ray(m, d, start, np.array([-1.0, 0.0, 0.0]), None, 1, -1, hit)
        return start_x - dist if dist >= 0 and int(hit[0]) in hand_geoms else -np.inf

    zs = np.arange(-g.finger_half_height, g.finger_half_height + 1e-12, resolution)
    inner = np.arange(-width / 2 + resolution / 2, width / 2, resolution)
    free = min(tip - front(y, z) for y in inner for z in zs)
    lanes = np.arange(width / 2 + resolution / 2, width / 2 + g.finger_width, resolution)
    overshoot = max(front(side * y, z) - tip for y in lanes for z in zs for side in (-1, 1))
    return float(free), float(overshoot)


__all__ = [
    "CLOSED_ANGLE",
    "PARK_POSITION",
    "TABLE_TOP",
    "GraspScene",
    "Physics",
    "measure_gripper_kinematics",
    "measure_hand_front",
    "quat_to_rotation",
    "rotation_to_quat",
    "scene_xml",
]
