"""The floating hands of the grasping env: each one typed description (:class:`Hand`) with its
MJCF, its geometry for the planner, its kinematics, its pads and fingers, its mass.

Two hands, both robosuite's models (read from the installed robosuite package without importing
it), chosen with ``gym.make(..., hand=NAME)`` (:func:`get_hand`):

``"robotiq85"`` (the default, :data:`ROBOTIQ_85`): the thesis' Robotiq 2F-85, robosuite's
``Robotiq85Gripper`` model (``robotiq_gripper_85.xml``), with three changes that make its physics
sound for grasp evaluation:

- robosuite couples the six linkage joints with two soft tendons (stiffness 0.4); here the
  four-bar linkage is closed exactly as in the 2F-85's URDF mimic joints, by joint equality
  constraints ``outer_knuckle = inner_knuckle = finger_joint`` and ``inner_finger = -finger_joint``
  (both sides), so the pads stay parallel and the mechanism has one degree of freedom;
- one position actuator on ``finger_joint`` with a **force limit** (``forcerange``) closes the
  hand; each pad then presses with ≈ :data:`GRIP_FORCE` newtons (measured on a held box);
- the pads get ``condim="4"`` (torsional friction) and sliding friction 1.0 (the links 0.5);
  the hand's base gets the 2F-85's datasheet mass (0.925 kg) less 0.25 kg for the linkage (whose
  links weigh 0.148 kg in robosuite's model, so the whole hand is 0.823 kg as modelled), and the
  whole hand gravity compensation (a floating hand held by an arm).

``"panda"`` (:data:`PANDA`): the Franka Emika hand, robosuite's ``PandaGripper`` model
(``panda_gripper.xml``): two fingers on slide joints (0 … 40 mm each). robosuite drives them
with two independent position actuators; here, as in the real hand's mimic mechanism, the
second finger is tied to the first by a joint equality (``finger_joint2 = -finger_joint1``) and
one position actuator on ``finger_joint1`` with a force limit of :data:`PANDA_FORCE_LIMIT`
(twice robosuite's per-finger 20 N) closes both; each pad then presses with ≈ 23 N on a held
box (measured; the 2F-85's are ≈ 24 N). The pads
(robosuite's 16 × 8 × 16 mm boxes) get ``condim="4"`` and friction 1.0, the finger and palm
meshes 0.5; the hand weighs the Franka hand's 0.73 kg; robosuite's finger damping (100 N·s/m),
armature (1 kg) and friction loss are replaced by values that close the fingers at most
0.2 m/s each (fully open to shut in free air: 0.6 s, measured; the 2F-85: 0.3 s), see
:func:`_panda_mjcf`.

Both hands float the same way: the hand's base is a free body welded (equality ``weld``, stiff
``solref``) to a mocap body that the execution moves. Mocap welding avoids the gimbal problems
of six actuated joints and keeps the hand exactly where it is told when nothing pushes it. Both
MJCFs are in robosuite's native gripper frame (fingers along +z, closing along y); the scene
mounts them so that the hand frame below holds.

Hand frame (the frame of the 10-D grasp action, origin at the grasp centre):

- ``x`` — **approach** axis, from the palm toward the object (the fingers point along +x);
- ``y`` — **closing** axis: the two pads face each other along y and close toward the centre;
- ``z`` — ``x × y``, the pads' broad side (GPD's "hand axis").

The grasp centre is the midpoint of the two pad centres when the hand is opened to the action's
``width``. The 2F-85's pads move on an arc: closing from fully open to fully shut moves them
:attr:`HandGeometry.closure_advance` (1.4 cm) further along the approach axis; the Panda's pads
slide straight (no advance).

Numbers of the 2F-85 as modelled (metres, measured on this model by forward kinematics and ray
casts, and used by the planner through ``ROBOTIQ_85.geometry``, also exported as :data:`HAND`):
aperture 0.085 between the pads' faces, pads 0.0335 long × 0.020 wide, fingers 0.012 thick (pad,
fingertip and inner-finger link), fingertips' front 0.01875 ahead of the pads' centre (the
fingertip reaches 2 mm beyond the pad), free finger length 0.043 in front of the inner knuckles
and palm (the knuckle links slope toward the pads: fully open, they are 43.4 mm behind the
fingertips' front beside the pads and 57 mm on the centre line), palm/knuckle block ±0.0725
along the closing axis and ±0.0375 along the hand axis, pad centres 0.130 (open) to 0.144
(shut) in front of the hand's base. The fingertip front and free length are checked against
the MJCF by ray casts (:func:`kdpe_gym.grasping.scene.measure_hand_front`). Not modelled: the
outer knuckles flare outward beyond the fingers' lanes (from 8.6 mm behind the fingertips at
the lane's outer edge to the palm's depth at ±0.0725), where the boxes have palm only.

The Panda's numbers (metres, read from robosuite's MJCF and the bounds of its collision meshes
``hand.stl`` and ``finger.stl`` as MuJoCo places them, see :data:`PANDA_GEOMETRY`): aperture
0.079 between the pads' faces (the real hand's 0.08 is the fingers' travel, 2 × 0.04; each pad
sits 0.5 mm inside its finger's joint position), pads 0.016 long × 0.016 wide, 0.4 mm proud of
the finger's inner face, fingers 0.027 thick (pad face to the finger hull's outer face) and
0.021 wide along the hand axis, fingertips 0.1062 and pad centres 0.0934 in front of the hand's
base at every opening (the pad ends 4.8 mm short of the fingertip), palm front 0.066 in front of
the base (free finger length 0.040), palm ±0.104 along the closing axis, ±0.032 along the hand
axis and 0.092 long.
"""

from __future__ import annotations

import functools
import importlib.util
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kdpe_gym.errors import InputError

GRIP_FORCE = 24.0
"""Normal force of each 2F-85 pad on a held box with the default force limit (newtons, measured)."""

HAND_MASS = 0.925
"""Mass of the 2F-85 (kg, Robotiq's datasheet); its base body gets this less 0.25 kg."""

CLOSED_ANGLE = 0.8
"""The 2F-85's ``finger_joint`` at fully shut (radians; the joint's upper limit)."""

LINK_FRICTION = 0.5
"""Sliding friction of the hands' links and palms (the pads' own is ``pad_friction``, ≥ 1 by
default); a lower ``pad_friction`` lowers them too."""

LEFT_PREFIX = "left_"
RIGHT_PREFIX = "right_"

PANDA_MASS = 0.73
"""Mass of the Franka hand with its fingers (kg, Franka's datasheet)."""

PANDA_FORCE_LIMIT = 40.0
"""Force limit of the Panda's closing actuator on ``finger_joint1`` (newtons); the coupled
fingers share it (≈ 23 N per pad on a held box, measured)."""

_FINGER_COUPLING = (
    ("right_outer_knuckle_joint", 1.0),
    ("left_inner_knuckle_joint", 1.0),
    ("right_inner_knuckle_joint", 1.0),
    ("left_inner_finger_joint", -1.0),
    ("right_inner_finger_joint", -1.0),
)


@dataclass(frozen=True)
class HandGeometry:
    """A hand as boxes in the hand frame, for planners (GPD's hand parameters).

    All in metres, in the hand frame defined in the module docstring (x approach, y closing,
    z hand axis), with the fingertips' front at ``x = tip``. The defaults are the 2F-85's.

    Attributes:
        max_width: distance between the pads' faces fully open (GPD: outer diameter minus two
            finger widths).
        finger_width: thickness of one finger along the closing axis.
        finger_depth: free length of the fingers in front of the palm and knuckles (GPD's
            ``hand_depth``): the closing region spans ``[tip - finger_depth, tip]``.
        pad_length: length of a pad along the approach axis (at the front of the finger).
        finger_half_height: half extent of the pads and fingers along the hand axis (GPD's
            ``hand_height`` / 2).
        palm_half_width: half extent of the palm and outer knuckles along the closing axis.
        palm_half_height: half extent of the palm along the hand axis.
        palm_length: length of the palm and wrist behind the fingers, along -x.
        closure_advance: how far the pads move along +x between fully open and fully shut.
        tip_to_centre: distance from the fingertips' front back to the pads' centre; ``None``:
            half the pad length (the pad ends at the fingertip).
    """

    max_width: float = 0.085
    finger_width: float = 0.012
    finger_depth: float = 0.043
    pad_length: float = 0.0335
    finger_half_height: float = 0.011
    palm_half_width: float = 0.0725
    palm_half_height: float = 0.0375
    palm_length: float = 0.12
    closure_advance: float = 0.014
    tip_to_centre: float | None = 0.01875

    @property
    def outer_diameter(self) -> float:
        """GPD's ``hand_outer_diameter``: the fingers' outer faces, fully open."""
        return self.max_width + 2 * self.finger_width

    def centre_from_tip(self) -> float:
        """Distance from the fingertips' front back to the grasp centre (the pads' centre)."""
        return self.pad_length / 2 if self.tip_to_centre is None else self.tip_to_centre


@dataclass(frozen=True)
class HandKinematics:
    """The closing actuator's target ↔ the pads' opening ↔ their depth, tabulated.

    Rows go from fully open to fully shut; between rows everything is linear (the 2F-85's rows
    are its forward kinematics at 0.05 rad steps; the Panda's slide is linear, two rows).

    Attributes:
        controls: the actuated joint's position (and the actuator's target) per row (radians
            for the 2F-85's ``finger_joint``, metres for the Panda's ``finger_joint1``).
        widths: distance between the pads' inner faces per row (metres, decreasing).
        depths: the pads' centre in front of the hand's base per row (metres).
        closed_control: the actuator's target when closing (fully shut).
        still_speed: the actuated joint's speed below which the closing fingers have stopped
            (its units per second; ≈ 1 mm/s of pad travel for both hands).
    """

    controls: tuple[float, ...]
    widths: tuple[float, ...]
    depths: tuple[float, ...]
    closed_control: float
    still_speed: float

    @property
    def min_width(self) -> float:
        """The opening when fully shut."""
        return self.widths[-1]

    @property
    def max_width(self) -> float:
        """The opening when fully open."""
        return self.widths[0]

    @functools.cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        # (widths, -widths, controls, sign · controls, depths, sign) with sign = ±1 so that the
        # signed controls increase, as np.interp needs (negation is exact)
        controls = np.asarray(self.controls)
        widths = np.asarray(self.widths)
        sign = 1.0 if controls[-1] >= controls[0] else -1.0
        return widths, -widths, controls, sign * controls, np.asarray(self.depths), sign

    def control_for_width(self, width: float) -> float:
        """The actuated joint's position that opens the pads' faces ``width`` metres apart."""
        _, neg_widths, controls, _, _, _ = self._tables
        w = float(min(max(width, self.widths[-1]), self.widths[0]))  # np.clip, without overhead
        return float(np.interp(-w, neg_widths, controls))

    def pad_depth_for_width(self, width: float) -> float:
        """Depth of the pads' centre in front of the hand base at opening ``width`` (metres)."""
        _, _, _, signed, depths, sign = self._tables
        return float(np.interp(sign * self.control_for_width(width), signed, depths))


def robosuite_gripper_dir(required: str = "robotiq_gripper_85.xml") -> Path:
    """The folder of robosuite's gripper models, found without importing robosuite."""
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(
            "robosuite is not installed; the grasping env uses its Robotiq 2F-85 and Panda "
            "gripper models (pip install robosuite==1.5.1)"
        )
    folder = Path(next(iter(spec.submodule_search_locations))) / "models/assets/grippers"
    if not (folder / required).is_file():
        raise FileNotFoundError(f"robosuite's {required} is missing under {folder}")
    return folder


@dataclass(frozen=True)
class GripperMjcf:
    """The hand's MJCF pieces, ready to paste into a scene.

    Attributes:
        meshdir: the folder the mesh ``file`` attributes are relative to.
        assets: ``<mesh>`` elements (XML text).
        body: the hand's base body with its fingers (XML text), in robosuite's native frame
            (fingers along +z, closing along y).
        equality: the joint-equality constraints coupling the fingers (XML text).
        actuator: the closing actuator (XML text); ``{force}`` is its force limit.
    """

    meshdir: str
    assets: str
    body: str
    equality: str
    actuator: str


@dataclass(frozen=True)
class Hand:
    """One hand the env can float: everything the scene, the execution and the planner need.

    Attributes:
        name: the ``hand=`` value of ``gym.make``.
        label: its name in messages and tables.
        geometry: its boxes for planners.
        kinematics: actuator target ↔ opening ↔ pad depth.
        mass: the whole hand's mass as modelled (kg; a test checks it against the MJCF).
        force_limit: the closing actuator's default force limit (N·m for a revolute actuated
            joint, N for a slide; ``Physics.grip_torque`` overrides it).
        finger_joints: the finger joints' names in the scene, the actuated one first.
        coupling: the other finger joints' positions per unit of the actuated one's.
        pad_geoms: the (left, right) pad geoms' names in the scene.
        left_geoms: every geom of the left finger (a contact with any of them holds the object).
        right_geoms: every geom of the right finger.
        build_mjcf: ``pad_friction → GripperMjcf`` (cached).
    """

    name: str
    label: str
    geometry: HandGeometry
    kinematics: HandKinematics
    mass: float
    force_limit: float
    finger_joints: tuple[str, ...]
    coupling: tuple[float, ...]
    pad_geoms: tuple[str, str]
    left_geoms: tuple[str, ...]
    right_geoms: tuple[str, ...]
    build_mjcf: Callable[[float], GripperMjcf] = field(repr=False)

    def mjcf(self, pad_friction: float = 1.0) -> GripperMjcf:
        """The hand's MJCF pieces with the pads' sliding friction ``pad_friction``."""
        return self.build_mjcf(pad_friction)

    def finger_qpos(self, control: float) -> np.ndarray:
        """Positions of :attr:`finger_joints` when the actuated joint is at ``control``."""
        return np.array([control] + [coef * control for coef in self.coupling])

    @property
    def max_width(self) -> float:
        """The widest opening between the pads' faces (metres)."""
        return self.geometry.max_width


def _hand_geom(geom: ET.Element, pad_friction: float) -> None:
    """Rewrite one of robosuite's collision geoms for the scene: ``gripper_`` names, group 2,
    colliding with the object and the table only (the hand's links never with each other), the
    scene's contact softness, link friction, and grippy pads (``condim`` 4)."""
    geom.set("name", "gripper_" + geom.get("name"))
    if geom.get("mesh"):
        geom.set("mesh", "gripper_" + geom.get("mesh"))
    geom.attrib.pop("solref", None)
    geom.set("contype", "2")
    geom.set("conaffinity", "0")
    geom.set("group", "2")
    # links and palm: hard plastic/aluminium (never grippier than the pads)
    geom.set("friction", f"{min(LINK_FRICTION, pad_friction)} 0.005 0.0001")
    if "pad" in geom.get("name"):
        geom.set("friction", f"{pad_friction} 0.01 0.0001")
        geom.set("condim", "4")
        geom.set("rgba", "0.25 0.75 0.3 1")


def _pieces(
    folder: Path, meshes: list[ET.Element], base: ET.Element, equality: str, actuator: str
) -> GripperMjcf:
    """The :class:`GripperMjcf` of a rewritten hand, its joints named ``gripper_*``."""
    for joint in base.iter("joint"):
        joint.set("name", "gripper_" + joint.get("name"))
    return GripperMjcf(
        meshdir=str(folder),
        assets="".join(ET.tostring(m, encoding="unicode") for m in meshes),
        body=ET.tostring(base, encoding="unicode"),
        equality=equality,
        actuator=actuator,
    )


@functools.cache
def gripper_mjcf(pad_friction: float = 1.0) -> GripperMjcf:
    """robosuite's 2F-85 rewritten as described in the module docstring (cached)."""
    folder = robosuite_gripper_dir()
    root = ET.parse(folder / "robotiq_gripper_85.xml").getroot()
    asset = root.find("asset")
    seen: set[str] = set()
    for mesh in list(asset):
        # visual meshes are left out (the collision meshes render well enough and compile
        # faster); robosuite's file also names one mesh twice.
        if mesh.get("name") in seen or "_vis" in mesh.get("file", ""):
            asset.remove(mesh)
            continue
        seen.add(mesh.get("name"))
        mesh.set("name", "gripper_" + mesh.get("name"))
    base = root.find("worldbody").find("body")
    for body in base.iter("body"):
        body.set("gravcomp", "1")
        for child in list(body):
            if child.tag == "site" or (child.tag == "geom" and child.get("contype") == "0"):
                body.remove(child)
            elif child.tag == "body" and child.get("name") == "eef":
                body.remove(child)
            elif child.tag == "geom":
                _hand_geom(child, pad_friction)
            elif child.tag == "inertial" and body.get("name") == "robotiq_85_adapter_link":
                child.set("mass", str(HAND_MASS - 0.25))
                child.set("diaginertia", "0.002 0.002 0.0015")
            elif child.tag == "joint":
                child.set("damping", "0.05")
                child.set("armature", "0.001")
        body.set("name", "gripper_" + body.get("name"))
    equality = "".join(
        f'<joint joint1="gripper_{name}" joint2="gripper_finger_joint" '
        f'polycoef="0 {coef} 0 0 0" solref="0.002 1"/>'
        for name, coef in _FINGER_COUPLING
    )
    actuator = (
        '<position name="gripper_close" joint="gripper_finger_joint" kp="10" kv="0.2" '
        f'ctrlrange="0 {CLOSED_ANGLE}" forcelimited="true" forcerange="-{{force}} {{force}}"/>'
    )
    return _pieces(folder, list(asset), base, equality, actuator)


# Panda: finger and fingertip inertials replaced (robosuite's 0.01 kg·m² are a thousand times a
# 15 g finger's); the palm carries the rest of the hand's mass.
_PANDA_FINGER_MASS = 0.015
_PANDA_TIP_MASS = 0.002
_PANDA_OPEN = 0.04  # finger_joint1 fully open (metres; the joint's upper limit)


@functools.cache
def _panda_mjcf(pad_friction: float = 1.0) -> GripperMjcf:
    """robosuite's Panda hand rewritten as described in the module docstring (cached).

    The closing actuator: ``kp`` 8000 N/m saturates the force limit once the fingers are 5 mm
    short of their target (fully shut), so the squeeze is the force limit for any object wider
    than 1 cm; joint damping 200 N·s/m bounds the free closing speed to 0.2 m/s per finger
    (robosuite's: 20 N / 100 N·s/m), armature 0.05 kg keeps the stiff servo stable at 2 ms steps.
    """
    folder = robosuite_gripper_dir("panda_gripper.xml")
    root = ET.parse(folder / "panda_gripper.xml").getroot()
    base = root.find("worldbody").find("body")
    used: set[str] = set()
    for body in base.iter("body"):
        body.set("gravcomp", "1")
        name = body.get("name")
        for child in list(body):
            visual = child.tag == "geom" and child.get("group") == "1"
            eef = child.tag == "body" and child.get("name") == "eef"
            if child.tag == "site" or visual or eef:
                body.remove(child)
            elif child.tag == "geom":
                if child.get("mesh"):
                    used.add(child.get("mesh"))
                if "pad" not in child.get("name"):
                    child.set("condim", "3")  # robosuite gives the finger meshes torsion too
                _hand_geom(child, pad_friction)
            elif child.tag == "inertial":
                child.attrib.pop("quat", None)
                if name == "right_gripper":
                    palm = PANDA_MASS - 2 * (_PANDA_FINGER_MASS + _PANDA_TIP_MASS)
                    child.set("pos", "0 0 0.03")
                    child.set("mass", f"{palm:.6g}")
                    child.set("diaginertia", "0.0022 0.0004 0.0022")
                elif name.endswith("finger"):
                    child.set("pos", "0 0 0.03")
                    child.set("mass", str(_PANDA_FINGER_MASS))
                    child.set("diaginertia", "4e-06 4e-06 1e-06")
                else:
                    child.set("mass", str(_PANDA_TIP_MASS))
                    child.set("diaginertia", "1e-07 1e-07 1e-07")
            elif child.tag == "joint":
                child.set("damping", "200")
                child.set("armature", "0.05")
                child.attrib.pop("frictionloss", None)
        body.set("name", "gripper_" + name)
    meshes = []
    for mesh in root.find("asset"):
        if mesh.get("name") in used:
            mesh.set("name", "gripper_" + mesh.get("name"))
            meshes.append(mesh)
    equality = (
        '<joint joint1="gripper_finger_joint2" joint2="gripper_finger_joint1" '
        'polycoef="0 -1 0 0 0" solref="0.002 1"/>'
    )
    actuator = (
        '<position name="gripper_close" joint="gripper_finger_joint1" kp="8000" '
        f'ctrlrange="0 {_PANDA_OPEN}" forcelimited="true" forcerange="-{{force}} {{force}}"/>'
    )
    return _pieces(folder, meshes, base, equality, actuator)


HAND = HandGeometry()
"""The 2F-85's numbers (see :class:`HandGeometry`; also ``ROBOTIQ_85.geometry``)."""

FINGER_JOINTS = ("gripper_finger_joint", *(f"gripper_{name}" for name, _ in _FINGER_COUPLING))
"""The 2F-85's six linkage joints; :func:`finger_qpos` gives their positions for one opening."""


def finger_qpos(angle: float) -> np.ndarray:
    """Positions of the 2F-85's :data:`FINGER_JOINTS` when ``finger_joint`` is at ``angle``."""
    return ROBOTIQ_85.finger_qpos(angle)


# Forward kinematics of the 2F-85 model (pad faces' distance and pad centres' depth in front of
# the hand base, metres) at finger_joint = 0, 0.05, ..., 0.8 rad; regenerate with
# `kdpe_gym.grasping.scene.measure_gripper_kinematics()` (a test checks they agree).
KINEMATICS_ANGLES = np.linspace(0.0, CLOSED_ANGLE, 17)
KINEMATICS_WIDTH = np.array(
    [
        0.08536, 0.08097, 0.07640, 0.07167, 0.06678, 0.06175, 0.05659, 0.05131, 0.04594,
        0.04047, 0.03493, 0.02932, 0.02367, 0.01798, 0.01228, 0.00656, 0.00086,
    ]
)  # fmt: skip
KINEMATICS_DEPTH = np.array(
    [
        0.13032, 0.13215, 0.13386, 0.13546, 0.13694, 0.13829, 0.13952, 0.14061, 0.14157,
        0.14240, 0.14309, 0.14364, 0.14404, 0.14431, 0.14443, 0.14442, 0.14425,
    ]
)  # fmt: skip

_LINKAGE = (
    "outer_knuckle_collision",
    "outer_finger_collision",
    "inner_finger_collision",
    "fingertip_collision",
    "fingerpad_collision",
    "inner_knuckle_collision",
)

ROBOTIQ_85 = Hand(
    name="robotiq85",
    label="2F-85",
    geometry=HAND,
    kinematics=HandKinematics(
        controls=tuple(KINEMATICS_ANGLES.tolist()),
        widths=tuple(KINEMATICS_WIDTH.tolist()),
        depths=tuple(KINEMATICS_DEPTH.tolist()),
        closed_control=CLOSED_ANGLE,
        still_speed=0.02,
    ),
    mass=0.822806,
    force_limit=2.5,
    finger_joints=FINGER_JOINTS,
    coupling=tuple(coef for _, coef in _FINGER_COUPLING),
    pad_geoms=("gripper_left_fingerpad_collision", "gripper_right_fingerpad_collision"),
    left_geoms=tuple(f"gripper_{LEFT_PREFIX}{g}" for g in _LINKAGE),
    right_geoms=tuple(f"gripper_{RIGHT_PREFIX}{g}" for g in _LINKAGE),
    build_mjcf=gripper_mjcf,
)
"""The Robotiq 2F-85 (``hand="robotiq85"``, the default)."""

PANDA_GEOMETRY = HandGeometry(
    max_width=0.079,
    finger_width=0.027,
    finger_depth=0.040,
    pad_length=0.016,
    finger_half_height=0.0105,
    palm_half_width=0.104,
    palm_half_height=0.032,
    palm_length=0.092,
    closure_advance=0.0,
    tip_to_centre=0.0128,
)
"""The Panda hand's boxes (see the module docstring for where each number comes from)."""

PANDA = Hand(
    name="panda",
    label="Panda hand",
    geometry=PANDA_GEOMETRY,
    kinematics=HandKinematics(
        controls=(_PANDA_OPEN, 0.0),
        widths=(2 * _PANDA_OPEN - 0.001, -0.001),
        depths=(0.0934, 0.0934),
        closed_control=0.0,
        still_speed=0.001,
    ),
    mass=PANDA_MASS,
    force_limit=PANDA_FORCE_LIMIT,
    finger_joints=("gripper_finger_joint1", "gripper_finger_joint2"),
    coupling=(-1.0,),
    pad_geoms=("gripper_finger1_pad_collision", "gripper_finger2_pad_collision"),
    left_geoms=("gripper_finger1_collision", "gripper_finger1_pad_collision"),
    right_geoms=("gripper_finger2_collision", "gripper_finger2_pad_collision"),
    build_mjcf=_panda_mjcf,
)
"""The Franka Emika Panda hand (``hand="panda"``)."""

HANDS: dict[str, Hand] = {ROBOTIQ_85.name: ROBOTIQ_85, PANDA.name: PANDA}
"""Every hand by its ``hand=`` name."""


def get_hand(hand: str | Hand) -> Hand:
    """The :class:`Hand` named ``hand`` (a :class:`Hand` is returned as is); an unknown name is
    an :class:`~kdpe_gym.errors.InputError`."""
    if isinstance(hand, Hand):
        return hand
    try:
        return HANDS[hand]
    except (KeyError, TypeError):
        raise InputError(f"unknown hand {hand!r}; known: {', '.join(HANDS)}") from None


def angle_for_width(width: float) -> float:
    """The 2F-85's ``finger_joint`` angle (radians) that opens the pads' faces ``width`` apart."""
    return ROBOTIQ_85.kinematics.control_for_width(width)


def pad_depth_for_width(width: float) -> float:
    """Depth of the 2F-85's pads' centre in front of the hand base at opening ``width`` (m)."""
    return ROBOTIQ_85.kinematics.pad_depth_for_width(width)
