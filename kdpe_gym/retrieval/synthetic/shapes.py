"""Geometry of concept parts: MuJoCo geoms, robosuite meshes, and the recipes that place them.

A concept is built from parts (a base, a body, a top part, side parts). Each part names a
*recipe* (``"box_body"``, ``"wings"``, ``"mesh_body"``…) with its dimensions; the recipe turns
them into geoms once it knows where the part attaches (:class:`Anchor`: the height it starts
at, the body's half-width and height). Because parts attach by anchor, a part of one category
fits the body of another: that is how chimeras and "the top part of another concept" are made.

Meshes are robosuite's object meshes (bottle, can, lemon, milk, bread, cereal); their bounds
come from trimesh so that a mesh part can be scaled to a target height and set on its base.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import trimesh

ROBOSUITE_MESHES: tuple[str, ...] = ("bottle", "can", "lemon", "milk", "bread", "cereal")


@dataclass(frozen=True)
class Geom:
    """One MuJoCo geom in a concept's (or prop's) local frame.

    Attributes:
        type: MuJoCo geom type (``box``, ``sphere``, ``capsule``, ``cylinder``, ``ellipsoid``,
            ``mesh``).
        size: MuJoCo ``size`` (half-sizes); for meshes the uniform scale as one value.
        pos: position (m) in the owner's frame.
        colour: a palette colour name (see ``PALETTE`` in ``concepts``).
        pattern: ``None`` (plain), ``"checkered"`` or ``"tiled"``.
        euler: XYZ Euler angles (radians).
        mesh: the robosuite mesh name for ``type == "mesh"``.
    """

    type: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    colour: str
    pattern: str | None = None
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh: str | None = None

    def shifted(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> Geom:
        """The same geom moved by (dx, dy, dz)."""
        x, y, z = self.pos
        return Geom(
            self.type, self.size, (x + dx, y + dy, z + dz), self.colour, self.pattern,
            self.euler, self.mesh,
        )  # fmt: skip

    def recoloured(self, colour: str, pattern: str | None = None) -> Geom:
        """The same geom in another colour (and pattern)."""
        return Geom(self.type, self.size, self.pos, colour, pattern, self.euler, self.mesh)

    def extent(self) -> tuple[float, float, float, float]:
        """Conservative (half-width in x/y, z min, z max, radius in xy) of the geom."""
        x, y, z = self.pos
        if self.type == "mesh":
            assert self.mesh is not None
            low, high = mesh_bounds(self.mesh)
            scale = self.size[0]
            half = max(abs(low[0]), abs(high[0]), abs(low[1]), abs(high[1])) * scale
            return half, z + low[2] * scale, z + high[2] * scale, math.hypot(x, y) + half
        if self.type == "box":
            half_xy = max(self.size[0], self.size[1])
            half_z = self.size[2]
        elif self.type == "sphere":
            half_xy = half_z = self.size[0]
        elif self.type in ("capsule", "cylinder"):
            radius, half_length = self.size[0], self.size[1]
            tilted = abs(self.euler[0]) > 0.1 or abs(self.euler[1]) > 0.1
            half_xy = max(radius, half_length) if tilted else radius
            half_z = (
                max(radius, half_length)
                if tilted
                else half_length + (radius if self.type == "capsule" else 0.0)
            )
        else:  # ellipsoid
            half_xy = max(self.size[0], self.size[1])
            half_z = self.size[2]
        return half_xy, z - half_z, z + half_z, math.hypot(x, y) + half_xy


@cache
def robosuite_mesh_path(name: str) -> Path:
    """The STL file of one of robosuite's object meshes (found without importing robosuite)."""
    if name not in ROBOSUITE_MESHES:
        raise ValueError(f"unknown mesh {name!r}; use one of {', '.join(ROBOSUITE_MESHES)}")
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("robosuite is not installed; its meshes are needed for concepts")
    root = Path(next(iter(spec.submodule_search_locations)))
    return root / "models" / "assets" / "objects" / "meshes" / f"{name}.stl"


@cache
def mesh_bounds(name: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Axis-aligned bounds (low, high) of a robosuite mesh at scale 1, read with trimesh."""
    mesh = trimesh.load(robosuite_mesh_path(name), force="mesh")
    low, high = mesh.bounds
    return (
        (float(low[0]), float(low[1]), float(low[2])),
        (float(high[0]), float(high[1]), float(high[2])),
    )


def mesh_scale_for_height(name: str, height: float) -> float:
    """The uniform scale that makes mesh ``name`` ``height`` metres tall."""
    low, high = mesh_bounds(name)
    return height / (high[2] - low[2])


def mesh_on(name: str, height: float, z: float, colour: str, pattern: str | None) -> Geom:
    """A mesh geom scaled to ``height``, standing on ``z`` and centred in x/y."""
    scale = mesh_scale_for_height(name, height)
    low, high = mesh_bounds(name)
    cx, cy = (low[0] + high[0]) / 2 * scale, (low[1] + high[1]) / 2 * scale
    return Geom("mesh", (scale,), (-cx, -cy, z - low[2] * scale), colour, pattern, mesh=name)


@dataclass(frozen=True)
class Anchor:
    """Where a part attaches: ``z`` is its bottom; ``half_width``/``body_height`` size the body."""

    z: float
    half_width: float
    body_height: float
    body_bottom: float


Recipe = Callable[[tuple[float, ...], Anchor, str, str | None, str], tuple[Geom, ...]]
"""A part recipe: (dims, anchor, colour, pattern, accent colour) → geoms."""


def _box_body(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    w, h = d
    return (Geom("box", (w, w * 0.85, h / 2), (0.0, 0.0, a.z + h / 2), c, p),)


def _cylinder_body(
    d: Sequence[float], a: Anchor, c: str, p: str | None, _: str
) -> tuple[Geom, ...]:
    w, h = d
    return (Geom("cylinder", (w, h / 2), (0.0, 0.0, a.z + h / 2), c, p),)


def _ellipsoid_body(
    d: Sequence[float], a: Anchor, c: str, p: str | None, _: str
) -> tuple[Geom, ...]:
    w, h = d
    return (Geom("ellipsoid", (w * 1.2, w, h / 2), (0.0, 0.0, a.z + h / 2), c, p),)


def _sphere_body(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (w,) = d
    return (Geom("sphere", (w,), (0.0, 0.0, a.z + w), c, p),)


def _capsule_body(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    w, h = d
    return (Geom("capsule", (w, max(h / 2 - w, 0.005)), (0.0, 0.0, a.z + h / 2), c, p),)


def _mesh_body(mesh: str) -> Recipe:
    def recipe(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
        (h,) = d
        return (mesh_on(mesh, h, a.z, c, p),)

    return recipe


def _disc_base(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    w, h = d
    return (Geom("cylinder", (w, h / 2), (0.0, 0.0, a.z + h / 2), c, p),)


def _legs(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    spread, h = d
    leg = (0.012, h / 2)
    return (
        Geom("cylinder", leg, (0.0, -spread, a.z + h / 2), c, p),
        Geom("cylinder", leg, (0.0, spread, a.z + h / 2), c, p),
        Geom("box", (0.03, 0.02, 0.006), (0.015, -spread, a.z + 0.006), accent),
        Geom("box", (0.03, 0.02, 0.006), (0.015, spread, a.z + 0.006), accent),
    )


def _wheels_base(
    d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str
) -> tuple[Geom, ...]:
    spread, r = d
    wheel = (r, 0.012)
    roll = (math.pi / 2, 0.0, 0.0)
    geoms = [Geom("box", (spread * 1.1, spread, r * 0.4), (0.0, 0.0, a.z + r * 1.2), accent)]
    for x in (-spread, spread):
        for y in (-spread, spread):
            geoms.append(Geom("cylinder", wheel, (x, y, a.z + r), c, p, roll))
    return tuple(geoms)


def _pot_base(
    d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str
) -> tuple[Geom, ...]:
    w, h = d
    return (
        Geom("cylinder", (w, h / 2), (0.0, 0.0, a.z + h / 2), c, p),
        Geom("cylinder", (w * 1.1, 0.008), (0.0, 0.0, a.z + h - 0.008), accent),
    )


def _box_head(
    d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str
) -> tuple[Geom, ...]:
    (s,) = d
    z = a.z + s
    return (
        Geom("box", (s, s, s), (0.0, 0.0, z), c, p),
        Geom("sphere", (s * 0.18,), (s, -s * 0.4, z + s * 0.2), accent),
        Geom("sphere", (s * 0.18,), (s, s * 0.4, z + s * 0.2), accent),
    )


def _sphere_head(
    d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str
) -> tuple[Geom, ...]:
    (r,) = d
    z = a.z + r * 0.9
    return (
        Geom("sphere", (r,), (0.0, 0.0, z), c, p),
        Geom("sphere", (r * 0.16,), (r * 0.9, -r * 0.35, z + r * 0.2), accent),
        Geom("sphere", (r * 0.16,), (r * 0.9, r * 0.35, z + r * 0.2), accent),
    )


def _beak_head(
    d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str
) -> tuple[Geom, ...]:
    (r,) = d
    z = a.z + r * 0.9
    return (
        Geom("sphere", (r,), (0.0, 0.0, z), c, p),
        Geom("ellipsoid", (r * 0.9, r * 0.25, r * 0.2), (r * 1.2, 0.0, z), accent),
    )


def _antenna(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    (h,) = d
    return (
        Geom("cylinder", (0.006, h / 2), (0.0, 0.0, a.z + h / 2), c, p),
        Geom("sphere", (0.022,), (0.0, 0.0, a.z + h + 0.015), accent),
    )


def _cap(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    (r,) = d
    return (
        Geom("ellipsoid", (r, r, r * 0.5), (0.0, 0.0, a.z + r * 0.2), c, p),
        Geom("sphere", (r * 0.15,), (r * 0.55, 0.0, a.z + r * 0.55), accent),
        Geom("sphere", (r * 0.12,), (-r * 0.2, r * 0.5, a.z + r * 0.5), accent),
    )


def _shade(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    r, h = d
    return (
        Geom("cylinder", (0.01, 0.03), (0.0, 0.0, a.z + 0.03), accent),
        Geom("cylinder", (r, h / 2), (0.0, 0.0, a.z + 0.06 + h / 2), c, p),
    )


def _nose_cone(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (h,) = d
    return (Geom("ellipsoid", (a.half_width, a.half_width, h), (0.0, 0.0, a.z), c, p),)


def _ears(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    (r,) = d
    y = max(a.half_width * 0.6, r)
    return (
        Geom("sphere", (r,), (0.0, -y, a.z + r * 0.6), c, p),
        Geom("sphere", (r,), (0.0, y, a.z + r * 0.6), c, p),
        Geom("sphere", (r * 0.5,), (r * 0.6, -y, a.z + r * 0.6), accent),
        Geom("sphere", (r * 0.5,), (r * 0.6, y, a.z + r * 0.6), accent),
    )


def _turret(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    r, h = d
    geoms = [Geom("cylinder", (r, h / 2), (0.0, 0.0, a.z + h / 2), c, p)]
    for k in range(4):
        angle = k * math.pi / 2
        geoms.append(
            Geom(
                "box",
                (0.015, 0.015, 0.015),
                (r * 0.8 * math.cos(angle), r * 0.8 * math.sin(angle), a.z + h + 0.015),
                accent,
            )
        )
    return tuple(geoms)


def _flower(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    (r,) = d
    z = a.z + r
    geoms = [Geom("sphere", (r * 0.6,), (0.0, 0.0, z), accent)]
    for k in range(5):
        angle = 2 * math.pi * k / 5
        geoms.append(
            Geom("sphere", (r * 0.5,), (r * math.cos(angle), r * math.sin(angle), z), c, p)
        )
    return tuple(geoms)


def _mesh_top(mesh: str) -> Recipe:
    def recipe(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
        (h,) = d
        return (mesh_on(mesh, h, a.z, c, p),)

    return recipe


def _side_z(a: Anchor) -> float:
    return a.body_bottom + a.body_height * 0.55


def _arms(d: Sequence[float], a: Anchor, c: str, p: str | None, accent: str) -> tuple[Geom, ...]:
    (length,) = d
    y = a.half_width + length / 2
    z = _side_z(a)
    roll = (math.pi / 2, 0.0, 0.0)
    return (
        Geom("capsule", (0.014, length / 2), (0.0, -y, z), c, p, roll),
        Geom("capsule", (0.014, length / 2), (0.0, y, z), c, p, roll),
        Geom("sphere", (0.022,), (0.0, -y - length / 2, z), accent),
        Geom("sphere", (0.022,), (0.0, y + length / 2, z), accent),
    )


def _wings(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (span,) = d
    z = _side_z(a)
    y = a.half_width + span * 0.4
    return (
        Geom("ellipsoid", (span * 0.5, span * 0.5, 0.01), (-0.02, -y, z), c, p, (0.5, 0.0, 0.0)),
        Geom("ellipsoid", (span * 0.5, span * 0.5, 0.01), (-0.02, y, z), c, p, (-0.5, 0.0, 0.0)),
    )


def _fins(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (size,) = d
    z = a.body_bottom + size * 0.6
    geoms = []
    for k in range(3):
        angle = 2 * math.pi * k / 3
        r = a.half_width + size * 0.5
        geoms.append(
            Geom(
                "box",
                (size * 0.5, 0.006, size * 0.6),
                (r * math.cos(angle), r * math.sin(angle), z),
                c,
                p,
                (0.0, 0.0, angle),
            )
        )
    return tuple(geoms)


def _handle(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (size,) = d
    z = _side_z(a)
    y = a.half_width + size * 0.5
    return (
        Geom("capsule", (0.012, size * 0.5), (0.0, y + size * 0.5, z), c, p),
        Geom("capsule", (0.012, size * 0.5), (0.0, y, z + size * 0.5), c, p, (math.pi / 2, 0, 0)),
        Geom("capsule", (0.012, size * 0.5), (0.0, y, z - size * 0.5), c, p, (math.pi / 2, 0, 0)),
    )


def _tentacles(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (length,) = d
    z = a.body_bottom + 0.02
    geoms = []
    for k in range(6):
        angle = 2 * math.pi * k / 6
        r = a.half_width * 0.9
        geoms.append(
            Geom(
                "capsule",
                (0.012, length / 2),
                (r * math.cos(angle), r * math.sin(angle), z),
                c,
                p,
                (-math.sin(angle) * 1.2, math.cos(angle) * 1.2, 0.0),
            )
        )
    return tuple(geoms)


def _buttons(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (r,) = d
    x = a.half_width * 1.05
    return tuple(
        Geom("sphere", (r,), (x, 0.0, a.body_bottom + a.body_height * f), c, p)
        for f in (0.3, 0.5, 0.7)
    )


def _side_wheels(d: Sequence[float], a: Anchor, c: str, p: str | None, _: str) -> tuple[Geom, ...]:
    (r,) = d
    y = a.half_width + 0.012
    roll = (math.pi / 2, 0.0, 0.0)
    z = a.body_bottom + r
    return (
        Geom("cylinder", (r, 0.012), (0.05, -y, z), c, p, roll),
        Geom("cylinder", (r, 0.012), (0.05, y, z), c, p, roll),
        Geom("cylinder", (r, 0.012), (-0.05, -y, z), c, p, roll),
        Geom("cylinder", (r, 0.012), (-0.05, y, z), c, p, roll),
    )


RECIPES: dict[str, Recipe] = {
    "box_body": _box_body,
    "cylinder_body": _cylinder_body,
    "ellipsoid_body": _ellipsoid_body,
    "sphere_body": _sphere_body,
    "capsule_body": _capsule_body,
    **{f"{mesh}_body": _mesh_body(mesh) for mesh in ROBOSUITE_MESHES},
    "disc_base": _disc_base,
    "legs": _legs,
    "wheels_base": _wheels_base,
    "pot_base": _pot_base,
    "box_head": _box_head,
    "sphere_head": _sphere_head,
    "beak_head": _beak_head,
    "antenna": _antenna,
    "cap": _cap,
    "shade": _shade,
    "nose_cone": _nose_cone,
    "ears": _ears,
    "turret": _turret,
    "flower": _flower,
    **{f"{mesh}_top": _mesh_top(mesh) for mesh in ("lemon", "can", "bread")},
    "arms": _arms,
    "wings": _wings,
    "fins": _fins,
    "handle": _handle,
    "tentacles": _tentacles,
    "buttons": _buttons,
    "side_wheels": _side_wheels,
}
"""Every part recipe by name."""


def part_height(recipe: str, dims: tuple[float, ...]) -> float:
    """How tall a base or body made by ``recipe`` is (the next part's anchor sits on it)."""
    if recipe == "sphere_body":
        return 2 * dims[0]
    if recipe == "legs":
        return dims[1]
    if recipe == "wheels_base":
        return dims[1] * 1.6
    if recipe.endswith("_body") and recipe[: -len("_body")] in ROBOSUITE_MESHES:
        return dims[0]
    return dims[-1]


def part_half_width(recipe: str, dims: tuple[float, ...]) -> float:
    """The half-width of a body made by ``recipe`` (side parts attach at it)."""
    if recipe.endswith("_body") and recipe[: -len("_body")] in ROBOSUITE_MESHES:
        mesh = recipe[: -len("_body")]
        low, high = mesh_bounds(mesh)
        scale = mesh_scale_for_height(mesh, dims[0])
        return max(abs(low[1]), abs(high[1]), abs(low[0]), abs(high[0])) * scale
    if recipe == "ellipsoid_body":
        return dims[0] * 1.2
    return dims[0]
