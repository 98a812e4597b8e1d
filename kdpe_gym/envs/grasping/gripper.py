"""The Robotiq 2F-85 as a floating hand: its MJCF (from robosuite's model), kinematics and sizes.

The hand is robosuite's ``Robotiq85Gripper`` model (``robotiq_gripper_85.xml`` and its collision
meshes, read from the installed robosuite package without importing it), with three changes that
make its physics sound for grasp evaluation:

- robosuite couples the six linkage joints with two soft tendons (stiffness 0.4); here the
  four-bar linkage is closed exactly as in the 2F-85's URDF mimic joints, by joint equality
  constraints ``outer_knuckle = inner_knuckle = finger_joint`` and ``inner_finger = -finger_joint``
  (both sides), so the pads stay parallel and the mechanism has one degree of freedom;
- one position actuator on ``finger_joint`` with a **force limit** (``forcerange``) closes the
  hand; each pad then presses with ≈ :data:`GRIP_FORCE` newtons (measured on a held box);
- the pads get ``condim="4"`` (torsional friction) and sliding friction 1.0 (the links 0.5);
  the hand is given
  the real 2F-85's mass (0.925 kg) and gravity compensation (a floating hand held by an arm).

The hand floats: a free body welded (equality ``weld``, stiff ``solref``) to a mocap body that
the execution moves. Mocap welding avoids the gimbal problems of six actuated joints and keeps
the hand exactly where it is told when nothing pushes it.

Hand frame (the frame of the 10-D grasp action, origin at the grasp centre):

- ``x`` — **approach** axis, from the palm toward the object (the fingers point along +x);
- ``y`` — **closing** axis: the two pads face each other along y and close toward the centre;
- ``z`` — ``x × y``, the pads' broad side (GPD's "hand axis").

The grasp centre is the midpoint of the two pad centres when the hand is opened to the action's
``width``. The 2F-85's pads move on an arc: closing from fully open to fully shut moves them
:attr:`HandGeometry.closure_advance` (1.4 cm) further along the approach axis.

Numbers of the 2F-85 as modelled (metres, measured on this model by forward kinematics and ray
casts, and used by the planner through :data:`HAND`): aperture 0.085 between the pads' faces,
pads 0.0335 long × 0.020 wide, fingers 0.012 thick (pad, fingertip and inner-finger link), free
finger length in front of the inner knuckles and palm 0.045, palm/knuckle block ±0.0725 along the
closing axis and ±0.0375 along the hand axis, pad centres 0.130 (open) to 0.144 (shut) in front
of the hand's base.
"""

from __future__ import annotations

import functools
import importlib.util
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GRIP_FORCE = 24.0
"""Normal force of each pad on a held box with the default force limit (newtons, measured)."""

HAND_MASS = 0.925
"""Mass of the 2F-85 (kg, Robotiq's datasheet), put on the hand's base body."""

CLOSED_ANGLE = 0.8
"""``finger_joint`` at fully shut (radians; the joint's upper limit)."""

LINK_FRICTION = 0.5
"""Sliding friction of the hand's links and palm (the pads' own is ``pad_friction``, ≥ 1 by
default); a lower ``pad_friction`` lowers them too."""

LEFT_PREFIX = "left_"
RIGHT_PREFIX = "right_"

# finger_joint (radians) → distance between the two pads' inner faces (metres), by forward
# kinematics of the model at 0.05 rad steps (see `_kinematics_table`).
_FINGER_COUPLING = (
    ("right_outer_knuckle_joint", 1.0),
    ("left_inner_knuckle_joint", 1.0),
    ("right_inner_knuckle_joint", 1.0),
    ("left_inner_finger_joint", -1.0),
    ("right_inner_finger_joint", -1.0),
)


@dataclass(frozen=True)
class HandGeometry:
    """The 2F-85 as boxes in the hand frame, for planners (GPD's hand parameters).

    All in metres, in the hand frame defined in the module docstring (x approach, y closing,
    z hand axis), with the fingertips' front at ``x = tip``.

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
    """

    max_width: float = 0.085
    finger_width: float = 0.012
    finger_depth: float = 0.045
    pad_length: float = 0.0335
    finger_half_height: float = 0.011
    palm_half_width: float = 0.0725
    palm_half_height: float = 0.0375
    palm_length: float = 0.12
    closure_advance: float = 0.014

    @property
    def outer_diameter(self) -> float:
        """GPD's ``hand_outer_diameter``: the fingers' outer faces, fully open."""
        return self.max_width + 2 * self.finger_width

    def centre_from_tip(self) -> float:
        """Distance from the fingertips' front back to the grasp centre (the pads' centre)."""
        return self.pad_length / 2


HAND = HandGeometry()
"""The 2F-85's numbers (see :class:`HandGeometry`)."""


def robosuite_gripper_dir() -> Path:
    """The folder of robosuite's gripper models, found without importing robosuite."""
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(
            "robosuite is not installed; the grasping env uses its Robotiq 2F-85 model "
            "(pip install robosuite==1.5.1)"
        )
    folder = Path(next(iter(spec.submodule_search_locations))) / "models/assets/grippers"
    if not (folder / "robotiq_gripper_85.xml").is_file():
        raise FileNotFoundError(f"robosuite's robotiq_gripper_85.xml is missing under {folder}")
    return folder


@dataclass(frozen=True)
class GripperMjcf:
    """The hand's MJCF pieces, ready to paste into a scene.

    Attributes:
        meshdir: the folder the mesh ``file`` attributes are relative to.
        assets: ``<mesh>`` elements (XML text).
        body: the hand's base body with its linkage (XML text), in robosuite's native frame
            (fingers along +z, closing along y).
        equality: the joint-equality constraints closing the linkage (XML text).
        actuator: the closing actuator (XML text); ``{force}`` is its torque limit.
    """

    meshdir: str
    assets: str
    body: str
    equality: str
    actuator: str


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
                child.set("name", "gripper_" + child.get("name"))
                if child.get("mesh"):
                    child.set("mesh", "gripper_" + child.get("mesh"))
                child.attrib.pop("solref", None)
                child.set("contype", "2")
                child.set("conaffinity", "0")
                child.set("group", "2")
                # links and palm: hard plastic/aluminium (never grippier than the pads)
                child.set("friction", f"{min(LINK_FRICTION, pad_friction)} 0.005 0.0001")
                if "pad" in child.get("name"):
                    child.set("friction", f"{pad_friction} 0.01 0.0001")
                    child.set("condim", "4")
                    child.set("rgba", "0.25 0.75 0.3 1")
            elif child.tag == "inertial" and body.get("name") == "robotiq_85_adapter_link":
                child.set("mass", str(HAND_MASS - 0.25))
                child.set("diaginertia", "0.002 0.002 0.0015")
            elif child.tag == "joint":
                child.set("damping", "0.05")
                child.set("armature", "0.001")
        body.set("name", "gripper_" + body.get("name"))
    for joint in base.iter("joint"):
        joint.set("name", "gripper_" + joint.get("name"))
    equality = "".join(
        f'<joint joint1="gripper_{name}" joint2="gripper_finger_joint" '
        f'polycoef="0 {coef} 0 0 0" solref="0.002 1"/>'
        for name, coef in _FINGER_COUPLING
    )
    actuator = (
        '<position name="gripper_close" joint="gripper_finger_joint" kp="10" kv="0.2" '
        f'ctrlrange="0 {CLOSED_ANGLE}" forcelimited="true" forcerange="-{{force}} {{force}}"/>'
    )
    return GripperMjcf(
        meshdir=str(folder),
        assets="".join(ET.tostring(m, encoding="unicode") for m in asset),
        body=ET.tostring(base, encoding="unicode"),
        equality=equality,
        actuator=actuator,
    )


FINGER_JOINTS = ("gripper_finger_joint", *(f"gripper_{name}" for name, _ in _FINGER_COUPLING))
"""The six linkage joints; :func:`finger_qpos` gives their positions for one opening."""


def finger_qpos(angle: float) -> np.ndarray:
    """Positions of :data:`FINGER_JOINTS` when ``finger_joint`` is at ``angle`` (radians)."""
    return np.array([angle] + [coef * angle for _, coef in _FINGER_COUPLING])


# Forward kinematics of the model (pad faces' distance and pad centres' depth in front of the
# hand base, metres) at finger_joint = 0, 0.05, ..., 0.8 rad; regenerate with
# `kdpe_gym.envs.grasping.scene.measure_gripper_kinematics()` (a test checks they agree).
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


def angle_for_width(width: float) -> float:
    """The ``finger_joint`` angle (radians) that opens the pads' faces ``width`` metres apart."""
    w = float(np.clip(width, KINEMATICS_WIDTH[-1], KINEMATICS_WIDTH[0]))
    return float(np.interp(-w, -KINEMATICS_WIDTH, KINEMATICS_ANGLES))


def pad_depth_for_width(width: float) -> float:
    """Depth of the pads' centre in front of the hand base at opening ``width`` (metres)."""
    return float(np.interp(angle_for_width(width), KINEMATICS_ANGLES, KINEMATICS_DEPTH))
