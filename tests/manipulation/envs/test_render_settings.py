"""Render settings: MJCF multisampling edit and name resolution."""

import xml.etree.ElementTree as ET

import pytest

from kdpe_gym.rendering import RenderSettings


def test_fast_writes_offsamples_zero() -> None:
    root = ET.fromstring("<mujoco><visual><map znear='0.001'/></visual></mujoco>")
    RenderSettings.fast().edit_xml(root)
    assert root.find("visual/quality").get("offsamples") == "0"
    assert root.find("visual/map").get("znear") == "0.001"


def test_robosuite_default_leaves_the_model_alone() -> None:
    root = ET.fromstring("<mujoco/>")
    RenderSettings.robosuite_default().edit_xml(root)
    assert root.find("visual") is None


def test_resolve_names() -> None:
    assert RenderSettings.resolve(None) == RenderSettings.fast()
    assert RenderSettings.resolve("robosuite").shadows
    custom = RenderSettings(shadows=True, multisamples=2)
    assert RenderSettings.resolve(custom) is custom
    with pytest.raises(ValueError, match="render_settings"):
        RenderSettings.resolve("pretty")
    with pytest.raises(ValueError, match="multisamples"):
        RenderSettings(multisamples=-1)
