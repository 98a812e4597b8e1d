"""Object models of the MimicGen tasks, rebuilt from robosuite 1.5 primitives.

MimicGen's coffee machine and pod are meshes that do not ship with robosuite; its assembly pieces
come from a ``BoxPatternObject`` that robosuite 1.5 does not have. This module rebuilds them from
boxes and cylinders with MimicGen's bounding boxes, so positions, clearances and the success
predicates of the tasks keep their meaning.

Every visual geom carries a textured material (a robosuite texture) whose name is prefixed by the
object's name, so the colour shift of :mod:`kdpe_gym.manipulation.envs.perturbation` (remove the
texture, paint
the average colour with lightness x 0.9) can act on any object through its body-name prefix.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from robosuite.models.objects import (
    BoxObject,
    CompositeBodyObject,
    CompositeObject,
    CylinderObject,
    HollowCylinderObject,
    MujocoObject,
)
from robosuite.utils.mjcf_utils import CustomMaterial, array_to_string

# --- MimicGen sizes (half-extents in metres, read from its asset bounding boxes) ---------------
MACHINE_BODY_HALF_SIZE = (0.0865, 0.1005, 0.1105)
"""Back tower of the machine (MimicGen ``coffee_body`` bounding box)."""
MACHINE_LID_HALF_SIZE = (0.0295, 0.044, 0.0095)
"""Lid plate (MimicGen ``coffee_lid`` bounding box)."""
MACHINE_BASE_HALF_SIZE = (0.042, 0.05, 0.005)
"""Drip plate in front of the tower (MimicGen ``coffee_base`` bounding box)."""
POD_RADIUS = 0.0243
POD_HALF_HEIGHT = 0.023103
HOLDER_OUTER_RADIUS = MACHINE_LID_HALF_SIZE[0]
"""The holder is as wide as the lid, as in MimicGen (0.0295 m)."""
HOLDER_INNER_RADIUS = 0.025
HOLDER_HALF_HEIGHT = 0.028
HOLDER_FLOOR_HALF_HEIGHT = 0.005
HOLDER_FLOOR_RAISE = 0.002
"""Gap between the holder's lower rim and its floor disc (MimicGen ``cup_base_offset``)."""
HOLDER_RING_GEOMS = 64
"""Boxes approximating the holder wall; inner apothem r_in cos(pi/64) = 0.02497 m > pod radius."""
LID_CLEARANCE_Y = 0.01
"""Gap between the tower's front face and the lid's hinge edge (MimicGen's value)."""
LID_CLEARANCE_Z = 0.005
"""Gap between the holder's upper rim and the closed lid's bottom face (MimicGen's value)."""
LID_OPEN_ANGLE = 2.0 * np.pi / 3.0
"""Upper limit of the lid hinge, and the angle the lid starts at (MimicGen)."""
LID_HINGE_DAMPING = 0.005
"""N*m*s/rad. With the 0.1 kg lid (inertia about the hinge ~2.5e-4 kg*m^2) this gives a 0.05 s
velocity time constant: a pushed lid swings shut in a fraction of a second without bouncing off
its stop, and gravity alone keeps an open lid resting on its upper limit (MimicGen's value)."""

PIECE_1_UNIT = 0.017
PIECE_2_UNIT = 0.02
BASE_UNIT = 0.019
"""Half-size of the unit boxes of the three assembly objects (MimicGen's values)."""


def _remove_contact_margin(obj: MujocoObject) -> None:
    """Drop the 1 mm contact margin robosuite gives every cylinder's collision geom.

    robosuite's ``CylinderObject`` sets ``margin=0.001``; MuJoCo then pushes geoms apart from 1 mm
    away, which makes the pod effectively 1 mm wider and jams it in the holder, whose wall clears
    it by only 0.67 mm (MimicGen's radii).
    """
    for geom in obj.get_obj().iter("geom"):
        if geom.get("margin") is not None:
            geom.set("margin", "0")


def textured_material(texture: str, name: str) -> CustomMaterial:
    """A robosuite material named ``name`` that wraps the built-in ``texture`` on a cube map.

    robosuite prefixes the material and texture names with the owning object's name, so
    ``textured_material("WoodRed", "redwood")`` on ``cubeA`` becomes ``cubeA_redwood_mat``.
    """
    return CustomMaterial(
        texture=texture,
        tex_name=name,
        mat_name=f"{name}_mat",
        tex_attrib={"type": "cube"},
        mat_attrib={"texrepeat": "1 1", "specular": "0.4", "shininess": "0.1"},
    )


class BoxPatternObject(CompositeObject):
    """A rigid object made of equal boxes on a 3D grid: ``pattern[k][i][j]`` > 0 fills a cell.

    ``k`` counts layers upwards (z), ``i`` runs along x and ``j`` along y; each filled cell is a box
    of half-size ``unit_half_size``. Any positive value fills the whole cell (MimicGen writes 0.9
    for some cells and still builds full boxes). The body frame sits at the centre of the grid's
    bounding box, so an object lying on a surface has its body ``nz * unit_half_size`` above it.
    Cell geoms are named ``cell_{k}_{i}_{j}`` (prefixed with the object's name).
    """

    def __init__(
        self,
        name: str,
        unit_half_size: float,
        pattern: Sequence[Sequence[Sequence[float]]],
        material: CustomMaterial,
        density: float,
    ) -> None:
        cells = np.asarray(pattern, dtype=float)
        if cells.ndim != 3 or not np.any(cells > 0):
            raise ValueError(
                f"pattern of {name!r} must be a non-empty 3D grid [layer][x][y] with at least one "
                f"filled cell, got shape {cells.shape}"
            )
        self.pattern = cells > 0
        nz, nx, ny = cells.shape
        self.unit_half_size = float(unit_half_size)
        unit = self.unit_half_size
        filled = [
            (k, i, j)
            for k in range(nz)
            for i in range(nx)
            for j in range(ny)
            if self.pattern[k, i, j]
        ]
        self.material = material
        super().__init__(
            name=name,
            total_size=[nx * unit, ny * unit, nz * unit],
            geom_types=["box"] * len(filled),
            geom_sizes=[[unit, unit, unit]] * len(filled),
            geom_locations=[[2 * unit * i, 2 * unit * j, 2 * unit * k] for k, i, j in filled],
            geom_names=[f"cell_{k}_{i}_{j}" for k, i, j in filled],
            geom_materials=[material.name] * len(filled),
            density=density,
            locations_relative_to_center=False,
        )
        self.append_material(material)


def piece_1_pattern() -> list[list[list[int]]]:
    """Piece 1: a 3x3 plate with a fin (one row of cells, two layers tall) along y on top."""
    plate = [[1, 1, 1], [1, 1, 1], [1, 1, 1]]
    fin = [[0, 0, 0], [1, 1, 1], [0, 0, 0]]
    return [plate, fin, fin]


def piece_2_pattern() -> list[list[list[int]]]:
    """Piece 2: a 3x3 block with a slot (two layers tall) along y underneath and a knob on top.

    The slot is one cell wide (2 x 0.02 m) and takes piece 1's fin (2 x 0.017 m) with 3 mm of
    play on each side.
    """
    slotted = [[1, 1, 1], [0, 0, 0], [1, 1, 1]]
    solid = [[1, 1, 1], [1, 1, 1], [1, 1, 1]]
    knob = [[0, 0, 0], [0, 1, 0], [0, 0, 0]]
    return [slotted, slotted, solid, knob]


def base_pattern() -> list[list[list[int]]]:
    """The base: a 5x5 plate with a centred 3x3 hole that takes piece 1's plate.

    The hole is 3 x 0.038 = 0.114 m wide and piece 1's plate 3 x 0.034 = 0.102 m, so the plate
    drops in with 6 mm of play on each side.
    """
    size = 5
    layer = [[0 if 1 <= i <= 3 and 1 <= j <= 3 else 1 for j in range(size)] for i in range(size)]
    return [layer]


class CoffeePodObject(CylinderObject):
    """The coffee pod: a textured cylinder of MimicGen's radius and height (density 100)."""

    def __init__(self, name: str = "coffee_pod") -> None:
        super().__init__(
            name=name,
            size=[POD_RADIUS, POD_HALF_HEIGHT],
            density=100.0,
            friction=(1.0, 0.005, 0.0001),
            material=textured_material("Ceramic", "ceramic"),
        )
        _remove_contact_margin(self)


class PodHolderObject(CompositeBodyObject):
    """Hollow cylinder (ring of boxes) with a floor disc raised 2 mm above its lower rim.

    Half-extents (0.0295, 0.0295, 0.028) as MimicGen's holder cup, whose bounding box its success
    predicate uses.
    """

    def __init__(self, name: str, material: CustomMaterial) -> None:
        ring = HollowCylinderObject(
            name="ring",
            outer_radius=HOLDER_OUTER_RADIUS,
            inner_radius=HOLDER_INNER_RADIUS,
            height=HOLDER_HALF_HEIGHT,
            ngeoms=HOLDER_RING_GEOMS,
            material=material,
            density=1000.0,
            solref=(0.02, 1.0),
            solimp=(0.998, 0.998, 0.001),
        )
        floor = CylinderObject(
            name="floor",
            size=[ring.int_r, HOLDER_FLOOR_HALF_HEIGHT],
            density=1000.0,
            solref=(0.02, 1.0),
            solimp=(0.998, 0.998, 0.001),
            material=material,
            joints=None,
        )
        _remove_contact_margin(floor)
        floor_z = -HOLDER_HALF_HEIGHT + HOLDER_FLOOR_HALF_HEIGHT + HOLDER_FLOOR_RAISE
        super().__init__(
            name=name,
            objects=[ring, floor],
            object_locations=[[0.0, 0.0, 0.0], [0.0, 0.0, floor_z]],
            joints=None,
            total_size=[HOLDER_OUTER_RADIUS, HOLDER_OUTER_RADIUS, HOLDER_HALF_HEIGHT],
        )


def _fixed_box(name: str, half_size: np.ndarray, material: CustomMaterial) -> BoxObject:
    """A jointless textured box of density 1000 (a rigid part of a composite body)."""
    return BoxObject(name=name, size=half_size, density=1000.0, material=material, joints=None)


class CoffeeMachineObject(CompositeBodyObject):
    """Coffee machine: tower, drip plate, pod holder on a bracket, and a hinged lid.

    Layout in the machine frame (origin at the centre of the bounding box, +y towards the front):
    the tower fills the back, the drip plate lies on the floor in front of it, the pod holder
    hangs from a bracket on the tower's front face just under the lid, and the lid covers the
    holder. All offsets follow MimicGen's composite (its meshes' bounding boxes); the holder is a
    primitive ring instead of a mesh cup.

    Lid: a box on a hinge about x along its **upper rear edge**, range [0, 2 pi / 3], damping
    ``LID_HINGE_DAMPING``. MimicGen puts the hinge at mid-thickness, which is harmless with its
    mesh; with a box tower the lid's rear edge would then sweep through the tower's front-top
    edge, while a hinge on the upper edge keeps the whole lid above the tower top at every angle.
    At 0 the closed lid lies 5 mm above the holder rim; at 2 pi / 3 it leans back past vertical
    and rests on its limit.

    Named parts (after robosuite's prefixing with ``name``): bodies ``{name}_pod_holder_root``
    (holder frame, centre of its bounding box) and ``{name}_lid_main`` (lid frame, centre of the
    closed lid); hinge joint ``{name}_lid_main_joint0``.
    """

    def __init__(self, name: str = "coffee_machine") -> None:
        body_half = np.array(MACHINE_BODY_HALF_SIZE)
        lid_half = np.array(MACHINE_LID_HALF_SIZE)
        base_half = np.array(MACHINE_BASE_HALF_SIZE)
        bracket_half = np.array([0.01, 0.9 * (lid_half[1] - lid_half[0]), 0.005])
        self.lid_half_size = lid_half
        self.holder_half_size = np.array(
            [HOLDER_OUTER_RADIUS, HOLDER_OUTER_RADIUS, HOLDER_HALF_HEIGHT]
        )
        total_half = np.array([body_half[0], body_half[1] + base_half[1], body_half[2]])

        # Heights and depths measured from the back-bottom of the bounding box, then centred.
        tower_front = 2.0 * body_half[1]
        lid_bottom = 2.0 * (body_half[2] - lid_half[2]) + LID_CLEARANCE_Z
        holder_top = lid_bottom - LID_CLEARANCE_Z
        centres_from_corner = {
            "tower": [body_half[0], body_half[1], body_half[2]],
            "lid": [
                body_half[0],
                tower_front + LID_CLEARANCE_Y + lid_half[1],
                lid_bottom + lid_half[2],
            ],
            "base": [body_half[0], tower_front + base_half[1], base_half[2]],
            "bracket": [body_half[0], tower_front + bracket_half[1], holder_top - bracket_half[2]],
            "holder": [
                body_half[0],
                tower_front + 2.0 * bracket_half[1] + HOLDER_OUTER_RADIUS,
                holder_top - HOLDER_HALF_HEIGHT,
            ],
        }
        centres = {key: np.array(value) - total_half for key, value in centres_from_corner.items()}

        ceramic_dark = textured_material("Ceramic", "ceramic")
        steel = textured_material("SteelBrushed", "steel")
        tower = _fixed_box("tower", body_half, ceramic_dark)
        lid = _fixed_box("lid", lid_half, steel)
        base = _fixed_box("base", base_half, ceramic_dark)
        bracket = _fixed_box("bracket", bracket_half, steel)
        holder = PodHolderObject(name="pod_holder", material=textured_material("Metal", "holder"))

        hinge = {
            "type": "hinge",
            "axis": "1 0 0",
            "pos": array_to_string([0.0, -lid_half[1], lid_half[2]]),
            "limited": "true",
            "range": f"0 {LID_OPEN_ANGLE}",
            "damping": str(LID_HINGE_DAMPING),
        }
        parts = {"tower": tower, "lid": lid, "base": base, "bracket": bracket, "holder": holder}
        super().__init__(
            name=name,
            objects=list(parts.values()),
            object_locations=[centres[key] for key in parts],
            body_joints={"lid_main": [hinge]},
            joints="default",
            total_size=total_half,
        )
