"""MimicGen's Stack Three task rebuilt for robosuite 1.5 (robosuite env name ``StackThree``).

Task:
    Stack the red cube A on the green cube B, then the blue cube C on A.

Randomizations (table frame, metres / radians):
    ``D0`` (default): each cube x, y in [-0.10, 0.10], yaw uniform in [0, 2 pi), dropped 1 cm above
    the table, no overlap (robosuite's sampler rejects colliding draws). ``D1``: x, y in
    [-0.20, 0.20], and the ``agentview`` camera takes MimicGen's full-table pose.
    The robot's initial joint noise is robosuite's default.

Success (MimicGen's predicate):
    A on B (A not grasped, A's centre more than 0.04 m above the table, A touching B) and C on A
    (C not grasped, C's centre more than 0.08 m above the table, C touching A).

Objects: cubes A (half-size 0.02, texture WoodRed), B (0.025, WoodGreen), C (0.02, WoodBlue).
Observations (``object`` modality): per cube position, quaternion (xyzw, w >= 0) and
gripper-to-cube vector.
"""

from __future__ import annotations

import numpy as np
from robosuite.models.arenas import TableArena
from robosuite.models.objects import BoxObject, MujocoObject

from kdpe_gym.manipulation.envs.tasks.objects import textured_material
from kdpe_gym.manipulation.envs.tasks.tabletop import PlacementBounds, TabletopTask

CUBE_HALF_SIZES = {"cubeA": 0.02, "cubeB": 0.025, "cubeC": 0.02}
CUBE_TEXTURES = {
    "cubeA": ("WoodRed", "redwood", (1.0, 0.0, 0.0, 1.0)),
    "cubeB": ("WoodGreen", "greenwood", (0.0, 1.0, 0.0, 1.0)),
    "cubeC": ("WoodBlue", "bluewood", (0.0, 0.0, 1.0, 1.0)),
}
A_ON_B_MIN_HEIGHT = 0.04
C_ON_A_MIN_HEIGHT = 0.08
"""Minimum height of a stacked cube's centre above the table (MimicGen's lift margins)."""

_HALF_RANGE = {"D0": 0.10, "D1": 0.20}


class StackThree(TabletopTask):
    """Stack cube A on cube B and cube C on cube A (MimicGen StackThree, D0/D1)."""

    LAYOUTS = tuple(_HALF_RANGE)

    def _build_objects(self) -> dict[str, MujocoObject]:
        """The three textured cubes, placed in the order A, B, C."""
        cubes: dict[str, MujocoObject] = {}
        for name, half in CUBE_HALF_SIZES.items():
            texture, material_name, rgba = CUBE_TEXTURES[name]
            cubes[name] = BoxObject(
                name=name,
                size=[half, half, half],
                rgba=list(rgba),
                material=textured_material(texture, material_name),
            )
        self.cubeA, self.cubeB, self.cubeC = cubes["cubeA"], cubes["cubeB"], cubes["cubeC"]
        return cubes

    def _placement_bounds(self) -> dict[str, PlacementBounds]:
        """Same square and uniform yaw for all cubes, dropped from 1 cm (MimicGen)."""
        half = _HALF_RANGE[self.layout]
        bounds = PlacementBounds(
            x=(-half, half), y=(-half, half), yaw=(0.0, 2.0 * np.pi), z_offset=0.01
        )
        return {name: bounds for name in CUBE_HALF_SIZES}

    def _configure_arena(self, arena: TableArena) -> None:
        """D1's wider placement needs the full-table ``agentview`` (as in MimicGen)."""
        super()._configure_arena(arena)
        if self.layout == "D1":
            self._use_full_table_agentview(arena)

    def _check_a_on_b(self) -> bool:
        """Cube A released, lifted above table + 0.04 and touching cube B."""
        return (
            not self._is_grasped(self.cubeA)
            and self._height_above_table("cubeA") > A_ON_B_MIN_HEIGHT
            and bool(self.check_contact(self.cubeA, self.cubeB))
        )

    def _check_c_on_a(self) -> bool:
        """Cube C released, lifted above table + 0.08 and touching cube A."""
        return (
            not self._is_grasped(self.cubeC)
            and self._height_above_table("cubeC") > C_ON_A_MIN_HEIGHT
            and bool(self.check_contact(self.cubeC, self.cubeA))
        )

    def _check_success(self) -> bool:
        """A stacked on B and C stacked on A."""
        return self._check_a_on_b() and self._check_c_on_a()
