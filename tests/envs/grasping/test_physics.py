"""Physics sanity of the grasp execution, through gym.make: a centred antipodal grasp across a
box's narrow side succeeds; the same grasp 5 cm beside the box is missed; a grasp through the
table collides; a grasp that cannot hold (friction turned down) slips."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.envs.grasping import TABLE_TOP, encode_grasp
from tests.envs.grasping.conftest import BOX_SIZE, DOWN_CLOSING_X, hand_rotation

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


def test_centred_grasp_across_the_narrow_side_succeeds(box_set) -> None:
    env, pos = _upright_box(box_set)
    _, reward, terminated, truncated, info = env.step(_top_grasp(pos))
    assert info["outcome"] == "success" and info["is_success"] and reward == 1.0
    assert terminated and not truncated
    assert info["lift_height"] == pytest.approx(0.15, abs=0.01)
    assert info["hold_time"] == pytest.approx(5.0)
    assert info["clearance"] >= 0.10


def test_the_same_grasp_5cm_beside_the_box_is_missed(box_set) -> None:
    env, pos = _upright_box(box_set)
    # the fingers close along x; move the hand along y until a 5 cm gap separates it from the box
    _, reward, _, _, info = env.step(_top_grasp(pos, dy=BOX_SIZE[1] / 2 + 0.05 + 0.011))
    assert info["outcome"] == "missed" and reward == 0.0
    assert info["lift_height"] == 0.0


def test_a_grasp_through_the_table_is_a_collision(box_set) -> None:
    env, pos = _upright_box(box_set)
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
