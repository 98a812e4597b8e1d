"""From (concepts, context) to a MuJoCo scene: placement, props, accessories, MJCF, cameras.

:func:`build_scene` places the concepts of a context (one, or two or three for relations),
applies its pose, property change, accessory, prop and room, and writes an MJCF string.
:func:`sample_views` draws the camera and lights of each image of the scene from a seeded
generator, following the context's view preset. Concepts face +x; the default camera looks
at them from the front (MuJoCo azimuth 180°) with jitter.
"""

from __future__ import annotations

import itertools
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from kdpe_gym.retrieval.synthetic.concepts import PALETTE, ConceptDesign
from kdpe_gym.retrieval.synthetic.contexts import STUDIO, Context, Room
from kdpe_gym.retrieval.synthetic.shapes import Geom, mesh_on, robosuite_mesh_path


@dataclass(frozen=True)
class Placed:
    """Geoms in a body frame with a pose: ``pos`` (m) and XYZ Euler angles ``euler`` (rad)."""

    geoms: tuple[Geom, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Scene:
    """A scene ready to render: its MJCF, where to look and how far, its view preset."""

    xml: str
    lookat: tuple[float, float, float]
    radius: float
    view: str | None
    light: tuple[float, float, float]


@dataclass(frozen=True)
class ViewSample:
    """The camera and lighting of one image."""

    azimuth: float
    elevation: float
    distance: float
    lookat: tuple[float, float, float]
    light_dir: tuple[float, float, float]
    light_diffuse: float
    ambient: float


@dataclass(frozen=True)
class _Bounds:
    height: float
    half_width: float
    top_front: float
    top_z: float
    body_top: float
    body_bottom: float


def _bounds(design: ConceptDesign, geoms: Sequence[Geom]) -> _Bounds:
    height = max(g.extent()[2] for g in geoms)
    half_width = max(g.extent()[3] for g in geoms)
    top_geoms = _top_geoms(design)
    top_front = max((g.pos[0] + g.extent()[0] for g in top_geoms), default=half_width)
    top_z = float(np.mean([g.pos[2] for g in top_geoms])) if top_geoms else height
    body = design.geoms()
    base_and_body = [g for g in body if g not in top_geoms]
    body_top = max((g.extent()[2] for g in base_and_body), default=height)
    return _Bounds(height, half_width, top_front, top_z, body_top, 0.0)


def _top_geoms(design: ConceptDesign) -> tuple[Geom, ...]:
    """The geoms of the concept's top part alone (its head, cap, antenna...)."""
    everything = design.geoms()
    without_top = set(design.geoms(omit=("top",)))
    return tuple(g for g in everything if g not in without_top)


def _hat_stack(b: _Bounds, colours: Sequence[str]) -> tuple[Geom, ...]:
    return tuple(
        Geom(
            "cylinder",
            (0.04 - 0.007 * k, 0.007),
            (0.0, 0.0, b.height + 0.007 + 0.014 * k),
            colours[k % 2],
        )
        for k in range(5)
    )


def _ring(radius: float, z: float, count: int, size: float, colour: str) -> tuple[Geom, ...]:
    return tuple(
        Geom(
            "box" if count < 10 else "sphere",
            (size, size, size * 1.6) if count < 10 else (size,),
            (
                radius * math.cos(2 * math.pi * k / count),
                radius * math.sin(2 * math.pi * k / count),
                z,
            ),
            colour,
        )
        for k in range(count)
    )


ACCESSORIES: dict[str, Callable[[_Bounds], tuple[Geom, ...]]] = {
    "top_hat": lambda b: (
        Geom("cylinder", (0.05, 0.004), (0.0, 0.0, b.height + 0.004), "black"),
        Geom("cylinder", (0.032, 0.035), (0.0, 0.0, b.height + 0.039), "black"),
        Geom("cylinder", (0.033, 0.006), (0.0, 0.0, b.height + 0.014), "red"),
    ),
    "party_hat": lambda b: _hat_stack(b, ("pink", "yellow")),
    "sunglasses": lambda b: (
        Geom(
            "cylinder",
            (0.016, 0.003),
            (b.top_front + 0.004, -0.02, b.top_z),
            "black",
            euler=(0.0, math.pi / 2, 0.0),
        ),
        Geom(
            "cylinder",
            (0.016, 0.003),
            (b.top_front + 0.004, 0.02, b.top_z),
            "black",
            euler=(0.0, math.pi / 2, 0.0),
        ),
        Geom("box", (0.003, 0.03, 0.003), (b.top_front + 0.004, 0.0, b.top_z + 0.008), "black"),
    ),
    "scarf": lambda b: (
        Geom(
            "cylinder",
            (b.half_width * 0.8 + 0.01, 0.012),
            (0.0, 0.0, b.body_top - 0.015),
            "red",
            "checkered",
        ),
        Geom(
            "box",
            (0.01, 0.015, 0.04),
            (b.half_width * 0.8 + 0.01, 0.02, b.body_top - 0.05),
            "red",
            "checkered",
        ),
    ),
    "backpack": lambda b: (
        Geom(
            "box",
            (0.025, 0.04, 0.045),
            (-(b.half_width * 0.8 + 0.025), 0.0, b.body_top - 0.06),
            "green",
        ),
        Geom(
            "box",
            (0.012, 0.035, 0.015),
            (-(b.half_width * 0.8 + 0.05), 0.0, b.body_top - 0.08),
            "lime",
        ),
    ),
    "crown": lambda b: (
        *_ring(0.03, b.height + 0.012, 6, 0.008, "gold"),
        Geom("cylinder", (0.035, 0.005), (0.0, 0.0, b.height + 0.004), "gold"),
    ),
    "bow_tie": lambda b: (
        Geom(
            "ellipsoid",
            (0.006, 0.018, 0.012),
            (b.half_width * 0.8 + 0.008, -0.016, b.body_top - 0.02),
            "magenta",
        ),
        Geom(
            "ellipsoid",
            (0.006, 0.018, 0.012),
            (b.half_width * 0.8 + 0.008, 0.016, b.body_top - 0.02),
            "magenta",
        ),
        Geom("sphere", (0.008,), (b.half_width * 0.8 + 0.01, 0.0, b.body_top - 0.02), "magenta"),
    ),
    "balloon": lambda b: (
        Geom("sphere", (0.045,), (0.0, b.half_width + 0.05, b.height + 0.12), "red"),
        Geom(
            "cylinder",
            (0.0015, (b.height + 0.075 - b.body_top * 0.6) / 2),
            (0.0, b.half_width + 0.05, (b.height + 0.075 + b.body_top * 0.6) / 2),
            "white",
        ),
    ),
    "helmet": lambda b: (Geom("ellipsoid", (0.045, 0.045, 0.03), (0.0, 0.0, b.height), "grey"),),
    "necklace": lambda b: _ring(b.half_width * 0.8 + 0.006, b.body_top - 0.01, 14, 0.006, "white"),
    "cape": lambda b: (
        Geom(
            "box",
            (0.004, b.half_width * 0.9, (b.body_top - b.body_bottom) * 0.45),
            (-(b.half_width * 0.85 + 0.01), 0.0, b.body_top - (b.body_top - b.body_bottom) * 0.45),
            "purple",
        ),
    ),
    "flag": lambda b: (
        Geom(
            "cylinder", (0.003, b.height * 0.6), (0.0, b.half_width + 0.02, b.height * 0.6), "brown"
        ),
        Geom(
            "box",
            (0.002, 0.035, 0.022),
            (0.0, b.half_width + 0.055, b.height * 1.1),
            "blue",
            "checkered",
        ),
    ),
}
"""Accessory recipes: geoms in the concept's frame, placed from its bounds."""


def _beside(b: _Bounds, gap: float) -> float:
    return b.half_width + gap


PROPS: dict[str, Callable[[_Bounds], tuple[Geom, ...]]] = {
    "mug": lambda b: (
        Geom("cylinder", (0.035, 0.04), (0.0, _beside(b, 0.06), 0.04), "white"),
        Geom("capsule", (0.008, 0.02), (0.0, _beside(b, 0.105), 0.045), "white"),
    ),
    "ball": lambda b: (Geom("sphere", (0.045,), (0.03, _beside(b, 0.07), 0.045), "red"),),
    "lemon": lambda b: (
        mesh_on("lemon", 0.06, 0.0, "yellow", None).shifted(0.02, _beside(b, 0.06)),
    ),
    "bottle": lambda b: (
        mesh_on("bottle", 0.2, 0.0, "green", None).shifted(0.0, _beside(b, 0.07)),
    ),
    "bread": lambda b: (
        mesh_on("bread", 0.07, 0.0, "brown", None).shifted(0.02, _beside(b, 0.08)),
    ),
    # the cereal box turned to show its broad face to the default (frontal) camera
    "cereal": lambda b: (
        replace(
            mesh_on("cereal", 0.28, 0.0, "orange", "tiled").shifted(-(b.half_width + 0.06), 0.0),
            euler=(0.0, 0.0, math.pi / 2),
        ),
    ),
    "cardboard_box": lambda b: tuple(
        Geom("box", size, pos, "beige")
        for size, pos in (
            ((0.006, b.half_width + 0.03, 0.05), (b.half_width + 0.03, 0.0, 0.05)),
            ((0.006, b.half_width + 0.03, 0.05), (-(b.half_width + 0.03), 0.0, 0.05)),
            ((b.half_width + 0.03, 0.006, 0.05), (0.0, b.half_width + 0.03, 0.05)),
            ((b.half_width + 0.03, 0.006, 0.05), (0.0, -(b.half_width + 0.03), 0.05)),
        )
    ),
    "can": lambda b: (mesh_on("can", 0.11, 0.0, "grey", None).shifted(0.0, _beside(b, 0.06)),),
    "milk": lambda b: (mesh_on("milk", 0.2, 0.0, "white", "tiled").shifted(0.0, _beside(b, 0.06)),),
    "blocks": lambda b: (
        Geom("box", (0.02, 0.02, 0.02), (0.03, _beside(b, 0.05), 0.02), "red"),
        Geom("box", (0.02, 0.02, 0.02), (0.03, _beside(b, 0.1), 0.02), "blue"),
        Geom("box", (0.02, 0.02, 0.02), (0.03, _beside(b, 0.075), 0.06), "yellow"),
    ),
    "plate": lambda b: (
        Geom("cylinder", (b.half_width + 0.04, 0.005), (0.0, 0.0, -0.004), "white"),
    ),
    "vase": lambda b: (
        Geom("cylinder", (0.03, 0.06), (0.0, _beside(b, 0.06), 0.06), "teal", "tiled"),
        Geom("sphere", (0.04,), (0.0, _beside(b, 0.06), 0.13), "teal"),
    ),
}
"""Prop recipes: geoms in the world frame beside (or around) a concept at the origin."""


def _posed(
    b: _Bounds, pose: str | None
) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[Geom, ...]]:
    """Body position, Euler angles and extra support geoms (boxes, a ball) of a pose."""
    half_pi = math.pi / 2
    if pose is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ()
    if pose in ("lying", "lying_other_side"):
        sign = 1.0 if pose == "lying" else -1.0
        return (0.0, sign * b.height / 2, b.half_width), (sign * half_pi, 0.0, 0.0), ()
    if pose == "face_down":
        return (b.height / 2, 0.0, b.half_width), (0.0, half_pi, 0.0), ()
    if pose == "upside_down":
        return (0.0, 0.0, b.height), (math.pi, 0.0, 0.0), ()
    if pose in ("tilted", "tilted_back"):
        angle = 0.45 if pose == "tilted" else -0.45
        return (0.0, 0.0, b.half_width * math.sin(abs(angle))), (0.0, angle, 0.0), ()
    if pose == "stacked":
        boxes = (
            Geom("box", (0.09, 0.09, 0.035), (0.0, 0.0, 0.035), "brown", "tiled"),
            Geom("box", (0.075, 0.075, 0.035), (0.0, 0.01, 0.105), "beige", "tiled"),
        )
        return (0.0, 0.0, 0.14), (0.0, 0.0, 0.0), boxes
    if pose == "floating":
        return (0.0, 0.0, 0.16), (0.0, 0.0, 0.0), ()
    if pose == "on_ball":
        return (
            (0.0, 0.0, 0.12),
            (0.0, 0.0, 0.0),
            (Geom("sphere", (0.06,), (0.0, 0.0, 0.06), "blue"),),
        )
    raise ValueError(f"unknown pose {pose!r}")


def _concept_geoms(concepts: Sequence[ConceptDesign], context: Context) -> tuple[Geom, ...]:
    """The first concept's geoms after the context's property change."""
    first = concepts[0]
    modification = context.modification
    if modification is None:
        return first.geoms()
    if modification == "no_top":
        return first.geoms(omit=("top",))
    if modification == "no_sides":
        return first.geoms(omit=("side",))
    if modification == "no_base":
        return first.geoms(omit=("base",))
    if modification.startswith("paint:"):
        return first.geoms(recolour=modification.split(":", 1)[1])
    if modification == "transplant_top":
        return first.with_part(concepts[1].part("top")).geoms()
    raise ValueError(f"unknown modification {modification!r}")


def _relation_layout(concepts: Sequence[ConceptDesign], relation: str) -> list[Placed]:
    """Place two or three concepts for a relation (the first concept is the subject)."""
    geoms = [c.geoms() for c in concepts]
    bounds = [_bounds(c, g) for c, g in zip(concepts, geoms, strict=True)]
    gap = 0.04
    if relation in ("next_to", "side_by_side", "far_apart"):
        spread = gap if relation != "far_apart" else 0.35
        offset = (bounds[0].half_width + bounds[1].half_width + spread) / 2
        return [Placed(geoms[0], (0.0, -offset, 0.0)), Placed(geoms[1], (0.0, offset, 0.0))]
    if relation in ("in_front_of", "behind"):
        depth = bounds[0].half_width + bounds[1].half_width + gap
        sign = 1.0 if relation == "in_front_of" else -1.0
        return [
            Placed(geoms[0], (sign * depth / 2, 0.03, 0.0)),
            Placed(geoms[1], (-sign * depth / 2, -0.03, 0.0)),
        ]
    if relation == "on_top_of":
        return [Placed(geoms[0], (0.0, 0.0, bounds[1].height)), Placed(geoms[1])]
    if relation == "facing":
        offset = (bounds[0].half_width + bounds[1].half_width + gap) / 2
        return [
            Placed(geoms[0], (0.0, -offset, 0.0), (0.0, 0.0, math.pi / 2)),
            Placed(geoms[1], (0.0, offset, 0.0), (0.0, 0.0, -math.pi / 2)),
        ]
    if relation in ("between", "row"):
        # "between": the subject stands in the middle; "row": the concepts in label order.
        order = [1, 0, 2] if relation == "between" else [0, 1, 2]
        widths = [bounds[i].half_width for i in order]
        centres = [0.0]
        for left, right in itertools.pairwise(widths):
            centres.append(centres[-1] + left + right + gap)
        shift = centres[1]
        placed = {
            order[k]: Placed(geoms[order[k]], (0.0, centres[k] - shift, 0.0)) for k in range(3)
        }
        return [placed[i] for i in range(3)]
    if relation == "stacked_three":
        z1 = bounds[2].height
        z0 = z1 + bounds[1].height
        return [
            Placed(geoms[0], (0.0, 0.0, z0)),
            Placed(geoms[1], (0.0, 0.0, z1)),
            Placed(geoms[2]),
        ]
    raise ValueError(f"unknown relation {relation!r}")


def _layout(concepts: Sequence[ConceptDesign], context: Context) -> list[Placed]:
    """Every body of the scene: concepts (posed, accessorised), props and supports."""
    if context.relation is not None:
        if len(concepts) != context.arity:
            raise ValueError(f"{context.key} needs {context.arity} concepts, got {len(concepts)}")
        return _relation_layout(concepts, context.relation)
    geoms = _concept_geoms(concepts, context)
    bounds = _bounds(concepts[0], geoms)
    if context.accessory is not None:
        geoms = geoms + ACCESSORIES[context.accessory](bounds)
    pos, euler, supports = _posed(bounds, context.pose)
    bodies = [Placed(geoms, pos, euler)]
    if supports:
        bodies.append(Placed(supports))
    if context.prop is not None:
        prop = PROPS[context.prop](bounds)
        bodies.append(Placed(prop))
        if context.prop == "plate":
            bodies[0] = Placed(geoms, (pos[0], pos[1], pos[2] + 0.002), euler)
    return bodies


def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{v:.5g}" for v in values)


def _rgb(colour: str) -> tuple[float, float, float]:
    return PALETTE[colour]


def _material_name(colour: str, pattern: str | None) -> str:
    return f"m_{colour}_{pattern or 'plain'}"


def scene_xml(bodies: Sequence[Placed], room: Room, image_size: int) -> str:
    """The MJCF of a scene (no physics is stepped; it is only rendered)."""
    root = ET.Element("mujoco", model="retrieval_scene")
    ET.SubElement(root, "compiler", angle="radian")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth=str(image_size), offheight=str(image_size), fovy="40")
    # The fast settings of kdpe_gym.rendering: no multisampling (shadows and reflections
    # are switched off on the scene by the renderer). Without shadows the shadow map is never
    # drawn, so it is not allocated either: MuJoCo's default 4096² map made each scene's
    # render context cost ≈ 45 ms of CPU instead of ≈ 9 ms.
    ET.SubElement(visual, "quality", offsamples="0", shadowsize="0")
    ET.SubElement(visual, "headlight", ambient=".3 .3 .3", diffuse=".35 .35 .35", specular="0 0 0")
    ET.SubElement(visual, "map", znear="0.01")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset, "texture", name="sky", type="skybox", builtin="gradient",
        rgb1=_fmt(room.sky_top), rgb2=_fmt(room.sky_bottom), width="32", height="32",
    )  # fmt: skip
    floor_texture = {"type": "2d", "name": "floor_tex", "width": "64", "height": "64"}
    if room.floor_pattern == "checker":
        floor_texture |= {
            "builtin": "checker",
            "rgb1": _fmt(room.floor),
            "rgb2": _fmt(room.floor_second),
        }
    elif room.floor_pattern == "tiles":
        floor_texture |= {
            "builtin": "flat",
            "mark": "edge",
            "rgb1": _fmt(room.floor),
            "markrgb": _fmt(room.floor_second),
        }
    else:
        floor_texture |= {"builtin": "flat", "rgb1": _fmt(room.floor), "rgb2": _fmt(room.floor)}
    ET.SubElement(asset, "texture", floor_texture)
    ET.SubElement(
        asset, "material", name="floor_mat", texture="floor_tex", texrepeat="8 8", specular="0.1"
    )
    materials: set[tuple[str, str | None]] = set()
    meshes: dict[tuple[str, float], str] = {}
    for body in bodies:
        for geom in body.geoms:
            materials.add((geom.colour, geom.pattern))
            if geom.type == "mesh":
                assert geom.mesh is not None
                meshes.setdefault((geom.mesh, geom.size[0]), f"mesh{len(meshes)}")
    for colour, pattern in sorted(materials, key=lambda item: (item[0], item[1] or "")):
        rgb = _rgb(colour)
        name = _material_name(colour, pattern)
        dark = tuple(0.45 * v for v in rgb)
        if pattern is None:
            ET.SubElement(asset, "material", name=name, rgba=_fmt((*rgb, 1.0)), specular="0.2")
            continue
        texture = {"name": f"t_{name}", "type": "cube", "width": "32", "height": "32"}
        if pattern == "checkered":
            texture |= {"builtin": "checker", "rgb1": _fmt(rgb), "rgb2": _fmt(dark)}
        else:
            texture |= {"builtin": "flat", "mark": "edge", "rgb1": _fmt(rgb), "markrgb": _fmt(dark)}
        ET.SubElement(asset, "texture", texture)
        ET.SubElement(
            asset, "material", name=name, texture=f"t_{name}", texrepeat="3 3", specular="0.2"
        )
    for (mesh, scale), name in meshes.items():
        ET.SubElement(
            asset, "mesh", name=name, file=str(robosuite_mesh_path(mesh)), scale=_fmt((scale,) * 3)
        )
    world = ET.SubElement(root, "worldbody")
    light = _fmt(room.light)
    ET.SubElement(
        world,
        "light",
        name="key",
        directional="true",
        dir="0.3 0.3 -1",
        diffuse=light,
        specular="0.1 0.1 0.1",
        castshadow="false",
    )
    ET.SubElement(
        world,
        "light",
        name="fill",
        directional="true",
        dir="-0.5 -0.2 -0.6",
        diffuse=_fmt(tuple(0.3 * v for v in room.light)),
        specular="0 0 0",
        castshadow="false",
    )
    floor_z = -0.04 if room.surface is not None else 0.0
    ET.SubElement(
        world,
        "geom",
        name="floor",
        type="plane",
        size="4 4 0.1",
        pos=f"0 0 {floor_z}",
        material="floor_mat",
    )
    if room.surface is not None:
        ET.SubElement(
            world,
            "geom",
            name="surface",
            type="box",
            size="0.5 0.5 0.02",
            pos="0 0 -0.02",
            rgba=_fmt((*room.surface, 1.0)),
        )
    for index, body in enumerate(bodies):
        element = ET.SubElement(
            world, "body", name=f"b{index}", pos=_fmt(body.pos), euler=_fmt(body.euler)
        )
        for geom in body.geoms:
            attributes = {
                "type": geom.type,
                "pos": _fmt(geom.pos),
                "euler": _fmt(geom.euler),
                "material": _material_name(geom.colour, geom.pattern),
                "contype": "0",
                "conaffinity": "0",
            }
            if geom.type == "mesh":
                assert geom.mesh is not None
                attributes["mesh"] = meshes[(geom.mesh, geom.size[0])]
            else:
                attributes["size"] = _fmt(geom.size)
            ET.SubElement(element, "geom", attributes)
    return ET.tostring(root, encoding="unicode")


def build_scene(
    concepts: Sequence[ConceptDesign], context: Context | None, image_size: int
) -> Scene:
    """The scene of ``concepts`` in ``context`` (``None``: alone in the studio)."""
    if context is None:
        bodies = [Placed(concepts[0].geoms())]
        room, view = STUDIO, None
    else:
        bodies = _layout(concepts, context)
        room, view = context.room or STUDIO, context.view
    lows, highs = [], []
    for body in bodies:
        rotation = _rotation(body.euler)
        for geom in body.geoms:
            half, z_low, z_high, _ = geom.extent()
            centre = rotation @ np.array(geom.pos) + np.array(body.pos)
            reach = max(half, (z_high - z_low) / 2)
            lows.append(centre - reach)
            highs.append(centre + reach)
    low = np.min(lows, axis=0)
    high = np.max(highs, axis=0)
    low[2] = max(low[2], -0.02)
    centre = (low + high) / 2
    radius = float(np.linalg.norm(high - low) / 2)
    return Scene(
        xml=scene_xml(bodies, room, image_size),
        lookat=(float(centre[0]), float(centre[1]), float(centre[2])),
        radius=max(radius, 0.08),
        view=view,
        light=room.light,
    )


def _rotation(euler: Sequence[float]) -> np.ndarray:
    """Rotation matrix of XYZ Euler angles as MuJoCo's default ``eulerseq="xyz"``."""
    rx, ry, rz = euler
    cx, sx, cy, sy, cz, sz = (
        math.cos(rx),
        math.sin(rx),
        math.cos(ry),
        math.sin(ry),
        math.cos(rz),
        math.sin(rz),
    )
    x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return x @ y @ z


_VIEW_PRESETS: dict[str | None, tuple[tuple[float, float], tuple[float, float], float, float]] = {
    # preset: (azimuth range, elevation range, distance factor, lookat height factor)
    None: ((145.0, 215.0), (-28.0, -8.0), 1.0, 1.0),
    "behind": ((-15.0, 15.0), (-25.0, -8.0), 1.0, 1.0),
    "left": ((255.0, 285.0), (-20.0, -6.0), 1.0, 1.0),
    "right": ((75.0, 105.0), (-20.0, -6.0), 1.0, 1.0),
    "close": ((160.0, 200.0), (-18.0, -5.0), 0.5, 1.3),
    "above": ((150.0, 210.0), (-85.0, -70.0), 1.0, 1.0),
    "low": ((155.0, 205.0), (-4.0, -1.0), 1.0, 0.8),
    "three_quarter_back": ((25.0, 60.0), (-25.0, -10.0), 1.0, 1.0),
    "far": ((150.0, 210.0), (-20.0, -8.0), 2.2, 1.0),
    "overhead_close": ((150.0, 210.0), (-70.0, -55.0), 0.6, 1.2),
}


def sample_views(scene: Scene, count: int, rng: np.random.Generator) -> tuple[ViewSample, ...]:
    """``count`` cameras and lightings for ``scene`` following its view preset, seeded."""
    azimuths, elevations, distance_factor, lookat_factor = _VIEW_PRESETS[scene.view]
    base_distance = 2.3 * scene.radius / math.sin(math.radians(20.0)) * 0.45
    views = []
    for _ in range(count):
        theta = rng.uniform(0.0, 2 * math.pi)
        tilt = rng.uniform(0.2, 0.8)
        light_dir = (math.cos(theta) * tilt, math.sin(theta) * tilt, -1.0)
        lookat = (scene.lookat[0], scene.lookat[1], scene.lookat[2] * lookat_factor)
        views.append(
            ViewSample(
                azimuth=float(rng.uniform(*azimuths)),
                elevation=float(rng.uniform(*elevations)),
                distance=float(base_distance * distance_factor * rng.uniform(0.9, 1.12)),
                lookat=lookat,
                light_dir=light_dir,
                light_diffuse=float(rng.uniform(0.45, 0.85)),
                ambient=float(rng.uniform(0.2, 0.38)),
            )
        )
    return tuple(views)
