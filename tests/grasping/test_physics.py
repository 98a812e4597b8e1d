"""Physics sanity of the grasp execution, through gym.make: a centred antipodal grasp across a
box's narrow side succeeds; the same grasp 5 cm beside the box is missed; a grasp through the
table collides (these three for both hands, the 2F-85 and the Panda hand); a grasp that cannot
hold (friction turned down) slips; the hands' kinematics tables match their models."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.grasping import TABLE_TOP, encode_grasp
from kdpe_gym.grasping.gripper import HANDS, get_hand
from kdpe_gym.grasping.scene import measure_gripper_kinematics
from tests.grasping.conftest import BOX_SIZE, DOWN_CLOSING_X, hand_rotation

ENV_ID = "kdpe_gym/GraspPartialView-v0"


def _upright_box(box_set, **kwargs):
    env = gym.make(ENV_ID, objects=box_set, **kwargs)
    env.reset(seed=0, options={"model_index": 0, "view_index": 0})
    pos, rot = env.unwrapped.view.object_pose
    assert np.allclose(rot, np.eye(3), atol=1e-3), "view 0 drops the box upright"
    assert pos[2] == pytest.approx(TABLE_TOP + BOX_SIZE[2] / 2, abs=2e-3)
    return env, pos


def _top_grasp(pos: np.ndarray, dx: float = 0.0, dy: float = 0.0, z: float | None = None):
    centre = pos + np.array([dx, dy, 0.0])
    centre[2] = pos[2] + BOX_SIZE[2] / 2 - 0.025 if z is None else z
    return encode_grasp(centre, DOWN_CLOSING_X, 0.07)


@pytest.mark.parametrize("hand", sorted(HANDS))
def test_centred_grasp_across_the_narrow_side_succeeds(box_set, hand) -> None:
    env, pos = _upright_box(box_set, hand=hand)
    _, reward, terminated, truncated, info = env.step(_top_grasp(pos))
    assert info["outcome"] == "success" and info["is_success"] and reward == 1.0
    assert terminated and not truncated
    assert info["lift_height"] == pytest.approx(0.15, abs=0.01)
    assert info["hold_time"] == pytest.approx(5.0)
    assert info["clearance"] >= 0.10


@pytest.mark.parametrize("hand", sorted(HANDS))
def test_the_same_grasp_5cm_beside_the_box_is_missed(box_set, hand) -> None:
    env, pos = _upright_box(box_set, hand=hand)
    # the fingers close along x; move the hand along y until a 5 cm gap separates it from the box
    half_height = get_hand(hand).geometry.finger_half_height
    _, reward, _, _, info = env.step(_top_grasp(pos, dy=BOX_SIZE[1] / 2 + 0.05 + half_height))
    assert info["outcome"] == "missed" and reward == 0.0
    assert info["lift_height"] == 0.0


@pytest.mark.parametrize("hand", sorted(HANDS))
def test_a_grasp_through_the_table_is_a_collision(box_set, hand) -> None:
    env, pos = _upright_box(box_set, hand=hand)
    _, _, _, _, info = env.step(_top_grasp(pos, dx=0.15, z=TABLE_TOP - 0.01))
    assert info["outcome"] == "collision" and not info["is_success"]
    assert "table" in info["detail"]


def test_a_grasp_into_the_object_is_a_collision(box_set) -> None:
    env, pos = _upright_box(box_set)
    # closing across the 8 cm side with the pads opened only 6 cm: the fingers hit the box
    centre = pos + np.array([0.0, 0.0, BOX_SIZE[2] / 2 - 0.025])
    rot = hand_rotation((0.0, 0.0, -1.0), (0.0, 1.0, 0.0))
    _, _, _, _, info = env.step(encode_grasp(centre, rot, 0.06))
    assert info["outcome"] == "collision" and "object" in info["detail"]


def test_a_grasp_that_cannot_hold_slips(box_set) -> None:
    env, pos = _upright_box(box_set, pad_friction=0.05, object_friction=0.05)
    _, reward, _, _, info = env.step(_top_grasp(pos))
    assert info["outcome"] == "slipped" and reward == 0.0
    assert info["hold_time"] < 5.0 or info["clearance"] < 0.10


@pytest.mark.parametrize("hand", sorted(HANDS))
def test_kinematics_tables_match_the_model(hand) -> None:
    spec = get_hand(hand)
    controls, widths, depths = measure_gripper_kinematics(hand=spec)
    np.testing.assert_allclose(controls, spec.kinematics.controls)
    np.testing.assert_allclose(widths, spec.kinematics.widths, atol=2e-5)
    np.testing.assert_allclose(depths, spec.kinematics.depths, atol=2e-5)
    assert spec.kinematics.max_width == pytest.approx(spec.geometry.max_width, abs=1e-3)


@pytest.mark.parametrize("hand", sorted(HANDS))
def test_hand_mass_and_pad_contacts_are_as_described(box_set, hand) -> None:
    env, _ = _upright_box(box_set, hand=hand)
    scene, spec = env.unwrapped.view.scene, get_hand(hand)
    assert scene.model.body_subtreemass[scene.hand_body] == pytest.approx(spec.mass, abs=1e-6)
    for name in spec.pad_geoms:
        geom = scene.model.geom(name)
        assert geom.condim[0] == 4 and geom.friction[0] >= 1.0
    # the closing actuator is force-limited at the hand's limit
    assert scene.model.actuator_forcelimited[0]
    assert scene.model.actuator_forcerange[0, 1] == pytest.approx(spec.force_limit)
