"""GraspPartialView-v0 through gym.make: registration, checkers, seeding, observations, actions,
ground truth, rendering."""

from __future__ import annotations

import random
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from scipy.spatial import cKDTree
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.errors import InputError
from kdpe_gym.grasping import (
    TABLE_TOP,
    decode_grasp,
    encode_grasp,
    sample_episode,
    split_of,
)
from kdpe_gym.grasping.gripper import PANDA
from tests.grasping.conftest import DOWN_CLOSING_X, object_pixels

ENV_ID = "kdpe_gym/GraspPartialView-v0"


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID)
    yield e
    e.close()


def test_registered_with_its_entry_point_and_no_time_limit() -> None:
    spec = gym.spec(ENV_ID)
    assert spec.entry_point == "kdpe_gym.grasping.env:GraspPartialViewEnv"
    assert spec.max_episode_steps is None


def test_gymnasium_and_sb3_checkers_pass() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(ENV_ID).unwrapped)


def test_the_panda_hand_passes_the_checkers_and_narrows_the_action_space() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(gym.make(ENV_ID, hand="panda").unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(ENV_ID, hand="panda").unwrapped)
    e = gym.make(ENV_ID, hand="panda")
    assert e.action_space.high[9] == np.float32(PANDA.max_width) < 0.085
    _, info = e.reset(seed=1)
    assert info["hand"] == "panda" and e.unwrapped.hand is PANDA
    with pytest.raises(ValueError, match="Panda hand's range"):
        e.step(encode_grasp([0, 0, TABLE_TOP + 0.5], DOWN_CLOSING_X, 0.085))
    e.close()


def test_an_unknown_hand_is_a_one_line_input_error() -> None:
    with pytest.raises(InputError, match="unknown hand 'shadow'; known: robotiq85, panda") as err:
        gym.make(ENV_ID, hand="shadow")
    assert "\n" not in str(err.value)


def test_observation_layout(env) -> None:
    obs, info = env.reset(seed=5)
    assert set(obs) == {"points", "camera_pose", "camera_intrinsics"}
    assert obs["points"].shape == (2048, 3) and obs["points"].dtype == np.float32
    assert obs["camera_pose"].shape == (4, 4) and obs["camera_intrinsics"].shape == (3, 3)
    assert env.observation_space.contains(obs)
    assert info["num_visible"] > 100
    assert info["is_success"] is False and info["outcome"] == "none"
    assert info["table_height"] == TABLE_TOP
    # every observed point lies on the object's surface (ray casting is exact)
    gt = env.unwrapped.ground_truth_points(16384)
    dist, _ = cKDTree(gt).query(obs["points"])
    assert np.percentile(dist, 95) < 0.004
    # and they project inside the image, in front of the camera
    pose, k = obs["camera_pose"].astype(float), obs["camera_intrinsics"].astype(float)
    cam = (obs["points"] - pose[:3, 3]) @ pose[:3, :3]
    assert np.all(cam[:, 2] > 0)
    uv = cam[:, :2] / cam[:, 2:] * [k[0, 0], k[1, 1]] + [k[0, 2], k[1, 2]]
    assert np.all((uv >= -1) & (uv <= [k[0, 2] * 2 + 1, k[1, 2] * 2 + 1]))


def test_reset_picks_model_and_view_from_the_seed_alone() -> None:
    a = gym.make(ENV_ID, split="holdout_views")
    _, info = a.reset(seed=11)
    assert (info["model_index"], info["view_index"]) == sample_episode(
        "procedural", "holdout_views", 11
    )
    assert split_of("procedural", info["model_index"], info["view_index"]) == "holdout_views"
    a.reset(seed=3)
    _, again = a.reset(seed=11)
    assert again["model_index"] == info["model_index"] and again["view_index"] == info["view_index"]


def test_same_seed_same_cloud_and_outcome_bit_for_bit_and_global_rngs_untouched() -> None:
    np.random.seed(123)  # noqa: NPY002
    random.seed(123)
    numpy_state, python_state = np.random.get_state(), random.getstate()  # noqa: NPY002
    runs = []
    for _ in range(2):
        e = gym.make(ENV_ID, depth_noise=0.001)
        obs, info = e.reset(seed=21)
        grasp = encode_grasp(e.unwrapped.view.object_pose[0] + [0, 0, 0.01], DOWN_CLOSING_X, 0.085)
        _, _, _, _, final = e.step(grasp)
        runs.append((obs, info, final))
    (o1, i1, f1), (o2, i2, f2) = runs
    for key in o1:
        assert np.array_equal(o1[key], o2[key])
    assert i1 == i2
    assert {k: f1[k] for k in ("outcome", "lift_height", "hold_time", "clearance")} == {
        k: f2[k] for k in ("outcome", "lift_height", "hold_time", "clearance")
    }
    after_numpy = np.random.get_state()  # noqa: NPY002
    assert np.array_equal(numpy_state[1], after_numpy[1])
    assert numpy_state[2:] == after_numpy[2:]
    assert random.getstate() == python_state


def test_depth_noise_moves_points_reproducibly() -> None:
    clean = gym.make(ENV_ID).reset(seed=4)[0]["points"]
    noisy = gym.make(ENV_ID, depth_noise=0.002).reset(seed=4)[0]["points"]
    assert not np.array_equal(clean, noisy)
    assert np.array_equal(noisy, gym.make(ENV_ID, depth_noise=0.002).reset(seed=4)[0]["points"])


def test_depth_mode_adds_depth_and_mask() -> None:
    e = gym.make(ENV_ID, obs_mode="depth", num_points=512)
    obs, info = e.reset(seed=2)
    h, w = 360, 480
    assert obs["depth"].shape == (h, w) and obs["depth"].dtype == np.float32
    assert obs["mask"].shape == (h, w) and obs["mask"].dtype == np.uint8
    assert int(obs["mask"].sum()) == info["num_visible"]
    assert obs["points"].shape == (512, 3)
    assert (obs["depth"][obs["mask"] == 1] > 0).all()
    # the table fills the rest of the view at 0.4-0.9 m
    table = obs["depth"][(obs["mask"] == 0) & (obs["depth"] > 0)]
    assert table.size > 0.5 * h * w and 0.3 < float(np.median(table)) < 1.0


def test_rgbd_colour_image_is_seen_from_the_depth_camera() -> None:
    # the colour image must come from the camera that cast the depth: the object's pixels there
    # match the ray-cast mask (a stale camera pose once showed the table's edge instead)
    e = gym.make(ENV_ID, obs_mode="rgbd", num_points=256)
    for seed in (0, 1):
        obs, _ = e.reset(seed=seed)
        seen, mask = object_pixels(obs["rgb"]), obs["mask"].astype(bool)
        assert (seen & mask).sum() / (seen | mask).sum() > 0.6, seed
    e.close()


def test_specific_model_and_view_and_split_check(env) -> None:
    _, info = env.reset(options={"model_index": 0, "view_index": 5})
    assert info["model_index"] == 0 and info["view_index"] == 5
    with pytest.raises(ValueError, match="holdout_models"):
        env.reset(options={"model_index": 3, "view_index": 5})  # model 3 is held out


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(9), "10-D"),
        (np.full(10, np.nan), "NaN"),
        (np.array([0, 0, 1, 1, 0, 0, 2, 0, 0, 0.05]), "degenerate"),
        (np.array([0, 0, 1, 0, 0, 0, 0, 0, 0, 0.05]), "degenerate"),
        (np.array([0, 0, 1, 1, 0, 0, 0, 1, 0, 0.2]), "width"),
        (np.array([0, 0, 1, 1, 0, 0, 0, 1, 0, -0.01]), "width"),
    ],
)
def test_bad_actions_raise_value_error(env, action, message) -> None:
    env.reset(seed=1)
    with pytest.raises(ValueError, match=message):
        env.step(action.astype(np.float32))


def test_one_grasp_per_episode() -> None:
    e = gym.make(ENV_ID).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        e.step(np.zeros(10, dtype=np.float32))
    e.reset(seed=0)
    grasp = encode_grasp([0, 0, TABLE_TOP + 0.5], DOWN_CLOSING_X, 0.08)
    _, _, terminated, _, info = e.step(grasp)
    assert terminated and info["outcome"] == "missed"
    with pytest.raises(RuntimeError, match="reset"):
        e.step(grasp)


def test_encode_decode_round_trip() -> None:
    centre, rot, width = decode_grasp(encode_grasp([0.1, -0.2, 0.9], DOWN_CLOSING_X, 0.05))
    assert np.allclose(centre, [0.1, -0.2, 0.9], atol=1e-6)
    assert np.allclose(rot, DOWN_CLOSING_X, atol=1e-6) and width == pytest.approx(0.05)


def test_ground_truth_and_normalised_frame(env) -> None:
    env.reset(seed=8)
    u = env.unwrapped
    gt = u.ground_truth_points(4096)
    assert gt.shape == (4096, 3)
    assert np.array_equal(gt, u.ground_truth_points(4096))
    assert gt[:, 2].min() >= TABLE_TOP - 0.002
    frame = u.normalised_frame()
    norm = frame.to_normalised(gt)
    assert norm.min() >= -0.5 - 1e-6 and norm.max() <= 0.5 + 1e-6
    assert float((norm.max(0) - norm.min(0)).max()) == pytest.approx(1.0, abs=0.02)
    assert np.allclose(frame.to_world(norm), gt)
    assert np.allclose((frame.matrix @ np.c_[gt, np.ones(len(gt))].T).T[:, :3], norm)
    mesh = u.object_mesh()
    assert mesh.vertices.shape[1] == 3 and len(mesh.faces) > 0
    assert u.model.info.name.startswith(u.view.model.info.family)


def test_render_and_execution_video(tmp_path) -> None:
    imageio = pytest.importorskip("imageio.v2")
    e = gym.make(ENV_ID, render_mode="rgb_array", render_size=(120, 160))
    e.reset(seed=0)
    frame = e.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 1
    assert object_pixels(frame).sum() > 100  # the 3/4 view looks at the object
    e.step(encode_grasp([0, 0, TABLE_TOP + 0.5], DOWN_CLOSING_X, 0.08))
    frames = e.unwrapped.execution_frames
    assert len(frames) > 5
    path = tmp_path / "grasp.mp4"
    imageio.mimsave(path, frames, fps=e.metadata["render_fps"], macro_block_size=1)
    assert path.stat().st_size > 0
    e.close()
