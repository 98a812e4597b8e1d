"""Colour shift as an MJCF edit: colour arithmetic, texture averaging, targeted materials."""

import colorsys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from kdpe_gym.manipulation.envs.perturbation import ColorShift, shift_lightness, texture_mean_rgb


def test_shift_lightness_keeps_hue_and_saturation() -> None:
    rgb = (0.8, 0.4, 0.2)
    shifted = shift_lightness(rgb)
    h0, l0, s0 = colorsys.rgb_to_hls(*rgb)
    h1, l1, s1 = colorsys.rgb_to_hls(*shifted)
    assert h1 == pytest.approx(h0)
    assert s1 == pytest.approx(s0)
    assert l1 == pytest.approx(0.9 * l0)


def test_texture_mean_is_the_pixel_average(tmp_path: Path) -> None:
    pixels = np.zeros((4, 4, 3), dtype=np.uint8)
    pixels[:2] = (255, 0, 0)
    pixels[2:] = (0, 0, 255)
    path = tmp_path / "half.png"
    Image.fromarray(pixels).save(path)
    assert texture_mean_rgb(str(path)) == pytest.approx((0.5, 0.0, 0.5))


def test_missing_texture_file_says_so() -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        texture_mean_rgb("/nonexistent/texture.png")


def _scene(texture_file: Path) -> str:
    return f"""
<mujoco>
  <asset>
    <texture name="wood" type="cube" file="{texture_file}"/>
    <material name="wood_mat" texture="wood" texrepeat="1 1" specular="0.4"/>
  </asset>
  <worldbody>
    <body name="cube_main">
      <geom name="cube_g0" type="box" size="0.02 0.02 0.02" rgba="0.5 0 0 1"/>
      <geom name="cube_vis" type="box" size="0.02 0.02 0.02" material="wood_mat" rgba="1 1 1 1"/>
    </body>
    <body name="table"><geom name="table_vis" type="box" size="1 1 0.1" material="wood_mat"/></body>
  </worldbody>
</mujoco>"""


def test_edit_replaces_only_the_objects_material(tmp_path: Path) -> None:
    path = tmp_path / "green.png"
    Image.fromarray(np.full((2, 2, 3), (0, 200, 0), dtype=np.uint8)).save(path)
    root = ET.fromstring(ColorShift(("cube_",)).edit_xml(_scene(path)))
    geoms = {g.get("name"): g for g in root.iter("geom")}
    materials = {m.get("name"): m for m in root.iter("material")}
    new = materials[geoms["cube_vis"].get("material")]
    assert new.get("texture") is None
    assert "rgba" not in geoms["cube_vis"].attrib
    assert new.get("specular") == "0.4"
    expected = shift_lightness((0.0, 200 / 255, 0.0))
    assert [float(v) for v in new.get("rgba").split()] == pytest.approx([*expected, 1.0], abs=1e-6)
    # Collision geom and other bodies sharing the material are untouched.
    assert geoms["cube_g0"].get("rgba") == "0.5 0 0 1"
    assert geoms["table_vis"].get("material") == "wood_mat"
    assert materials["wood_mat"].get("texture") == "wood"


def test_edit_with_wrong_prefix_raises(tmp_path: Path) -> None:
    path = tmp_path / "t.png"
    Image.fromarray(np.zeros((2, 2, 3), dtype=np.uint8)).save(path)
    with pytest.raises(ValueError, match="no textured material"):
        ColorShift(("mug_",)).edit_xml(_scene(path))
    with pytest.raises(ValueError, match="at least one"):
        ColorShift(())
