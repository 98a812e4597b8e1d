"""MimicGen's Three Piece Assembly rebuilt for robosuite 1.5 (env name ``ThreePieceAssembly``).

Task:
    Insert piece 1 (a plate with a fin) into the hole of the base, then put piece 2 (a block with
    a slot underneath and a knob on top) over piece 1's fin.

Randomizations (table frame, metres / radians):
    ``D0`` (default): the base fixed at the table centre, yaw 0; pieces 1 and 2 x, y in
    [-0.22, 0.22], yaw pi/2 (so fin and slot are aligned), no overlap. ``D1``: the base also
    anywhere in [-0.22, 0.22]^2. Every object is dropped 1 mm above the table. The ``agentview``
    camera takes MimicGen's full-table pose. The robot's initial joint noise is robosuite's default.

Success (MimicGen's predicate):
    piece 1 within 0.02 m of the base in xy and not grasped; piece 2 within 0.02 m of piece 1 in
    xy, its centre within 0.02 m of base height + 0.08 m, and not grasped.

Objects (unit-box patterns as in MimicGen, see :mod:`kdpe_gym.manipulation.envs.tasks.objects`):
base 5x5
cells of half-size 0.019 with a 3x3 hole, density 10000 (heavy, so it stays put); piece 1 cells
of 0.017, piece 2 cells of 0.02, density 100; all textured WoodRed.
Observations (``object`` modality): per object position, quaternion (xyzw, w >= 0) and
gripper-to-object vector, for the base, piece 1 and piece 2.
"""

from __future__ import annotations

import numpy as np
from robosuite.models.arenas import TableArena
from robosuite.models.objects import MujocoObject

from kdpe_gym.manipulation.envs.tasks.objects import (
    BASE_UNIT,
    PIECE_1_UNIT,
    PIECE_2_UNIT,
    BoxPatternObject,
    base_pattern,
    piece_1_pattern,
    piece_2_pattern,
    textured_material,
)
from kdpe_gym.manipulation.envs.tasks.tabletop import PlacementBounds, TabletopTask

XY_TOLERANCE = 0.02
Z_TOLERANCE = 0.02
"""MimicGen's assembly tolerances, metres."""
PIECE_2_TARGET_HEIGHT = 4 * PIECE_2_UNIT
"""Piece 2's centre should sit this far above the base's centre (MimicGen: 4 x 0.02 m)."""
PIECE_YAW = 1.5708
"""Yaw of both pieces at the start (MimicGen's value)."""

_PIECE_BOUNDS = PlacementBounds(
    x=(-0.22, 0.22), y=(-0.22, 0.22), yaw=(PIECE_YAW, PIECE_YAW), z_offset=0.001
)
_LAYOUTS = {
    "D0": {
        "base": PlacementBounds(x=(0.0, 0.0), y=(0.0, 0.0), yaw=(0.0, 0.0), z_offset=0.001),
        "piece_1": _PIECE_BOUNDS,
        "piece_2": _PIECE_BOUNDS,
    },
    "D1": {
        "base": PlacementBounds(x=(-0.22, 0.22), y=(-0.22, 0.22), yaw=(0.0, 0.0), z_offset=0.001),
        "piece_1": _PIECE_BOUNDS,
        "piece_2": _PIECE_BOUNDS,
    },
}


class ThreePieceAssembly(TabletopTask):
    """Assemble piece 1 into the base and piece 2 onto piece 1 (MimicGen, D0/D1)."""

    LAYOUTS = tuple(_LAYOUTS)

    def _build_objects(self) -> dict[str, MujocoObject]:
        """Base (placed first), piece 1 and piece 2, each with its own WoodRed material."""
        wood = textured_material("WoodRed", "redwood")  # prefixed per object: base_redwood_mat...
        self.base = BoxPatternObject("base", BASE_UNIT, base_pattern(), wood, 10000.0)
        self.piece_1 = BoxPatternObject("piece_1", PIECE_1_UNIT, piece_1_pattern(), wood, 100.0)
        self.piece_2 = BoxPatternObject("piece_2", PIECE_2_UNIT, piece_2_pattern(), wood, 100.0)
        return {"base": self.base, "piece_1": self.piece_1, "piece_2": self.piece_2}

    def _placement_bounds(self) -> dict[str, PlacementBounds]:
        """MimicGen's ThreePieceAssembly_D0 / _D1 bounds."""
        return dict(_LAYOUTS[self.layout])

    def _configure_arena(self, arena: TableArena) -> None:
        """MimicGen widens ``agentview`` to the full table for this task in every layout."""
        super()._configure_arena(arena)
        self._use_full_table_agentview(arena)

    def _xy(self, name: str) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[self.obj_body_id[name]][:2])

    def _check_piece_1_assembled(self) -> bool:
        """Piece 1 within 0.02 m of the base in xy and released."""
        close = np.linalg.norm(self._xy("piece_1") - self._xy("base")) < XY_TOLERANCE
        return bool(close) and not self._is_grasped(self.piece_1)

    def _check_piece_2_assembled(self) -> bool:
        """Piece 2 within 0.02 m of piece 1 in xy, at base + 0.08 +- 0.02 m, and released."""
        close = np.linalg.norm(self._xy("piece_2") - self._xy("piece_1")) < XY_TOLERANCE
        base_z = self.sim.data.body_xpos[self.obj_body_id["base"]][2]
        piece_2_z = self.sim.data.body_xpos[self.obj_body_id["piece_2"]][2]
        at_height = abs(piece_2_z - (base_z + PIECE_2_TARGET_HEIGHT)) < Z_TOLERANCE
        return bool(close and at_height) and not self._is_grasped(self.piece_2)

    def _check_success(self) -> bool:
        """Both pieces assembled."""
        return self._check_piece_1_assembled() and self._check_piece_2_assembled()
