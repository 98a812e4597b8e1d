"""Colour perturbation of task objects as an edit of the MJCF (thesis 8.4.1 and 8.8).

The protocol: remove the texture of the task object(s) and paint them in the texture's average
colour with its HSL lightness multiplied by 0.9. The colour is computed from the texture image
itself (robosuite ships its textures as PNG files inside the package), so the perturbation is
the same on every machine and needs nothing downloaded.

The edit is a function from MJCF text to MJCF text (:meth:`ColorShift.edit_xml`). robosuite runs
its XML processors every time it rebuilds the model, which its default ``hard_reset=True`` does
at every reset, so a processor-based edit survives every episode. Only visual materials change:
collision geoms, masses and every other physical quantity are untouched, so a colour-shifted
environment simulates exactly like the original one.
"""

from __future__ import annotations

import colorsys
import functools
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

LIGHTNESS_FACTOR = 0.9
"""HSL lightness multiplier of the thesis protocol (L × 0.9, "reduced by 10 %")."""


@functools.lru_cache(maxsize=64)
def texture_mean_rgb(path: str) -> tuple[float, float, float]:
    """Average colour of a texture image as RGB in [0, 1] (alpha, if any, is ignored).

    Cached per path: textures are read once per process however many resets happen.
    """
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(
            f"texture file {path!r} does not exist; the colour shift needs the texture image "
            "to compute its average colour (is the robosuite installation complete?)"
        )
    with Image.open(file) as image:
        pixels = np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
    mean = pixels.reshape(-1, 3).mean(axis=0)
    return float(mean[0]), float(mean[1]), float(mean[2])


def shift_lightness(
    rgb: tuple[float, float, float], factor: float = LIGHTNESS_FACTOR
) -> tuple[float, float, float]:
    """Multiply the HSL lightness of an RGB colour in [0, 1] by ``factor``; keep hue, saturation."""
    if factor < 0:
        raise ValueError(f"lightness factor must be >= 0, got {factor}")
    hue, lightness, saturation = colorsys.rgb_to_hls(*rgb)
    red, green, blue = colorsys.hls_to_rgb(hue, min(1.0, lightness * factor), saturation)
    return red, green, blue


def _bodies_under(root: ET.Element, prefixes: tuple[str, ...]) -> Iterator[ET.Element]:
    """Bodies whose name starts with one of ``prefixes`` (outermost only; children come along)."""
    worldbody = root.find("worldbody")
    if worldbody is None:
        return

    def walk(element: ET.Element) -> Iterator[ET.Element]:
        for body in element.findall("body"):
            if body.get("name", "").startswith(prefixes):
                yield body
            else:
                yield from walk(body)

    yield from walk(worldbody)


@dataclass(frozen=True)
class ColorShift:
    """Recolour the textured materials of the bodies whose names start with ``body_prefixes``.

    Every material with a file texture used by a geom inside those bodies is replaced, for those
    geoms only, by a copy without the texture whose ``rgba`` is the texture's average colour with
    lightness × ``lightness_factor`` (alpha 1). Geoms elsewhere that share the material keep it.
    An explicit ``rgba`` on a recoloured geom is removed so the new material's colour shows
    (MuJoCo multiplies a texture by the geom colour; without the texture the material decides).

    Attributes:
        body_prefixes: body-name prefixes of the perturbed objects, e.g. ``("cube_",)``.
        lightness_factor: HSL lightness multiplier (0.9 in the thesis).
    """

    body_prefixes: tuple[str, ...]
    lightness_factor: float = LIGHTNESS_FACTOR

    def __post_init__(self) -> None:
        if not self.body_prefixes:
            raise ValueError(
                "ColorShift needs at least one body-name prefix of an object to perturb"
            )

    def edit_xml(self, xml: str) -> str:
        """Return ``xml`` with the objects' textured materials replaced by their shifted colours.

        Raises:
            ValueError: when no geom under the named bodies has a textured material (a wrong
                prefix would otherwise silently leave the scene unperturbed).
        """
        root = ET.fromstring(xml)
        asset = root.find("asset")
        if asset is None:
            raise ValueError("the MJCF has no <asset> section, so there is no texture to remove")
        materials = {m.get("name"): m for m in asset.findall("material")}
        textures = {t.get("name"): t for t in asset.findall("texture")}
        replaced: dict[str, str] = {}
        for body in _bodies_under(root, self.body_prefixes):
            for geom in body.iter("geom"):
                material_name = geom.get("material")
                material = materials.get(material_name)
                if material is None:
                    continue
                texture = textures.get(material.get("texture"))
                if texture is None or texture.get("file") is None:
                    continue
                if material_name not in replaced:
                    replaced[material_name] = self._add_flat_material(asset, material, texture)
                geom.set("material", replaced[material_name])
                geom.attrib.pop("rgba", None)
        if not replaced:
            raise ValueError(
                f"no textured material found on bodies starting with {self.body_prefixes}; "
                "check the perturbed body prefixes of this task's registry row"
            )
        return ET.tostring(root, encoding="unicode")

    def color_of(self, texture_file: str) -> tuple[float, float, float]:
        """The colour a texture is replaced with (RGB in [0, 1])."""
        return shift_lightness(texture_mean_rgb(texture_file), self.lightness_factor)

    def _add_flat_material(
        self, asset: ET.Element, material: ET.Element, texture: ET.Element
    ) -> str:
        red, green, blue = self.color_of(texture.get("file", ""))
        flat = ET.SubElement(asset, "material", dict(material.attrib))
        name = f"{material.get('name')}_colorshift"
        flat.set("name", name)
        for attribute in ("texture", "texrepeat", "texuniform"):
            flat.attrib.pop(attribute, None)
        flat.set("rgba", f"{red:.6f} {green:.6f} {blue:.6f} 1")
        return name
