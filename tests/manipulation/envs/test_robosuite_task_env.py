"""RobosuiteTaskEnv through gym.make: checkers, seeding, success, actions, errors, images."""

from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.geometry.rotations import axis_angle_to_matrix, matrix_to_axis_angle
from kdpe_gym.manipulation.envs.robosuite_env import RobosuiteTaskEnv
from tests.manipulation.envs.env_checks import (
    assert_checkers_pass,
    assert_same_simulation,
    slow_unless,
)

ALL_IDS = [
    f"kdpe_gym/{name}{suffix}"
    for name in ("Lift", "Can", "Square", "ToolHang")
    for suffix in ("-v0", "-ColorShift-v0")
]
FAST_IDS = {"kdpe_gym/Lift-v0", "kdpe_gym/Lift-ColorShift-v0"}


@pytest.fixture(scope="module")
def lift() -> Iterator[gym.Env]:
    env = gym.make("kdpe_gym/Lift-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def lift_delta() -> Iterator[gym.Env]:
    env = gym.make("kdpe_gym/Lift-v0", action_mode="delta")
    yield env
    env.close()


def _rollout(
    env: gym.Env, seed: int, steps: int, action_seed: int = 1234
) -> list[dict[str, np.ndarray]]:
    obs, _ = env.reset(seed=seed)
    action_rng = np.random.default_rng(action_seed)
    base = env.unwrapped.hold_action()
    trajectory = [obs]
    for _ in range(steps):
        action = base.copy()
        action[:3] += action_rng.uniform(-0.03, 0.03, 3)
        action[9] = action_rng.uniform(-1, 1)
        obs, *_ = env.step(action)
        trajectory.append(obs)
    return trajectory


# --------------------------------------------------------------------------- checkers


@pytest.mark.parametrize("env_id", slow_unless(ALL_IDS, FAST_IDS))
def test_gymnasium_and_sb3_checkers_pass(env_id: str) -> None:
    assert_checkers_pass(env_id)


@pytest.mark.slow
def test_checkers_pass_in_image_mode() -> None:
    assert_checkers_pass("kdpe_gym/Lift-v0", obs_mode="both", image_size=32, skip_render_check=True)


# --------------------------------------------------------------------------- spaces, obs


def test_spaces_and_observation_keys(lift: gym.Env) -> None:
    obs, info = lift.reset(seed=0)
    assert set(obs) == {"robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object"}
    assert obs["object"].shape == (10,)
    assert all(v.dtype == np.float32 for v in obs.values())
    assert lift.observation_space.contains(obs)
    assert info == {"is_success": False}
    assert lift.action_space.shape == (10,)
    assert np.all(np.isfinite(lift.action_space.low)) and np.all(
        np.isfinite(lift.action_space.high)
    )


def test_quaternions_are_canonical(lift: gym.Env) -> None:
    for seed in range(3):
        obs, _ = lift.reset(seed=seed)
        # The eef quaternion lives on the hemisphere of the top-down gripper, xyzw (1, 0, 0, 0).
        assert obs["robot0_eef_quat"][0] >= 0
        assert obs["object"][6] >= 0  # cube_quat is object[3:7], xyzw
        assert np.linalg.norm(obs["object"][3:7]) == pytest.approx(1.0, abs=1e-5)


def test_eef_quaternion_has_no_sign_flips_while_the_gripper_twists(lift: gym.Env) -> None:
    from kdpe_gym.geometry import matrix_to_rotation_6d, so3_exp

    obs, _ = lift.reset(seed=0)
    pos, rot = lift.unwrapped.eef_pose()
    quats = [obs["robot0_eef_quat"]]
    for yaw in np.linspace(-0.4, 0.4, 30):
        target = so3_exp(np.array([0.0, 0.0, yaw])) @ rot
        action = np.concatenate([pos, matrix_to_rotation_6d(target), [-1.0]])
        obs, *_ = lift.step(action.astype(np.float32))
        quats.append(obs["robot0_eef_quat"])
    jumps = np.linalg.norm(np.diff(np.array(quats), axis=0), axis=1)
    assert jumps.max() < 0.2, f"eef quaternion jumped by {jumps.max():.2f}"


def test_object_to_gripper_sensors_are_valid_right_after_reset() -> None:
    env = gym.make("kdpe_gym/Can-v0")
    try:
        obs, _ = env.reset(seed=0)
        # object = Can_to_eef_pos(3) | Can_to_eef_quat(4) | Can_pos(3) | Can_quat(4)
        assert np.linalg.norm(obs["object"][3:7]) == pytest.approx(1.0, abs=1e-5)
        assert np.linalg.norm(obs["object"][:3]) > 0.01
    finally:
        env.close()


def test_eef_pose_matches_observation(lift: gym.Env) -> None:
    obs, _ = lift.reset(seed=0)
    position, rotation = lift.unwrapped.eef_pose()
    np.testing.assert_allclose(position, obs["robot0_eef_pos"], atol=1e-6)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
    assert set(lift.unwrapped.object_poses()) == {"cube"}


# --------------------------------------------------------------------------- seeding


def test_same_seed_same_rollout_bit_for_bit(lift: gym.Env) -> None:
    first = _rollout(lift, seed=7, steps=8)
    np.random.random(10)  # noqa: NPY002 - the caller's global stream must not matter
    second = _rollout(lift, seed=7, steps=8)
    for a, b in zip(first, second, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])


def test_different_seeds_give_different_scenes(lift: gym.Env) -> None:
    objects = [lift.reset(seed=s)[0]["object"][:3] for s in range(4)]
    assert len({tuple(o) for o in objects}) == 4
    sizes = set()
    for s in range(4):
        lift.reset(seed=s)
        sim = lift.unwrapped.sim
        sizes.add(float(sim.model.geom_size[sim.model.geom_name2id("cube_g0")][0]))
    assert len(sizes) > 1  # the cube size is part of the seeded scene


def test_caller_global_rng_is_untouched(lift: gym.Env) -> None:
    before = np.random.get_state()  # noqa: NPY002 - the caller's stream, to compare against
    lift.reset(seed=3)
    lift.step(lift.unwrapped.hold_action())
    lift.reset()
    after = np.random.get_state()  # noqa: NPY002
    assert before[0] == after[0] and before[2:] == after[2:]
    np.testing.assert_array_equal(before[1], after[1])


def test_unseeded_reset_continues_the_env_generator() -> None:
    a = gym.make("kdpe_gym/Lift-v0")
    b = gym.make("kdpe_gym/Lift-v0")
    try:
        a.reset(seed=11)
        b.reset(seed=11)
        first = a.reset()[0]["object"]
        np.testing.assert_array_equal(first, b.reset()[0]["object"])
        assert not np.array_equal(first, a.reset(seed=11)[0]["object"])
    finally:
        a.close()
        b.close()


# --------------------------------------------------------------------------- success


def test_lift_success_and_near_miss(lift: gym.Env) -> None:
    lift.reset(seed=0)
    env = lift.unwrapped
    table_z = env.robosuite_env.model.mujoco_arena.table_offset[2]
    cube_xy = env.object_poses()["cube"][0][:2]
    env.set_object_pose("cube", [*cube_xy, table_z + 0.035])
    assert not env.is_success()
    env.set_object_pose("cube", [*cube_xy, table_z + 0.08])
    assert env.is_success()
    _, reward, terminated, truncated, info = lift.step(env.hold_action())
    assert info["is_success"] and terminated and not truncated and reward == 1.0


def test_success_does_not_terminate_when_disabled() -> None:
    env = gym.make("kdpe_gym/Lift-v0", terminate_on_success=False)
    try:
        env.reset(seed=0)
        inner = env.unwrapped
        table_z = inner.robosuite_env.model.mujoco_arena.table_offset[2]
        inner.set_object_pose("cube", [*inner.object_poses()["cube"][0][:2], table_z + 0.08])
        _, _, terminated, _, info = env.step(inner.hold_action())
        assert info["is_success"] and not terminated
    finally:
        env.close()


@pytest.mark.slow
def test_can_success_and_near_miss() -> None:
    env = gym.make("kdpe_gym/Can-v0")
    try:
        env.reset(seed=0)
        inner = env.unwrapped
        rs = inner.robosuite_env
        bin_low = np.asarray(rs.bin2_pos)  # the can's quadrant starts at bin2's centre
        inside = bin_low + np.array([rs.bin_size[0] / 4, rs.bin_size[1] / 4, 0.05])
        inner.set_object_pose("Can", inside)
        assert inner.is_success()
        inner.set_object_pose("Can", inside - [rs.bin_size[0] / 4 + 0.02, 0.0, 0.0])
        assert not inner.is_success()
    finally:
        env.close()


@pytest.mark.slow
def test_square_success_and_near_miss() -> None:
    env = gym.make("kdpe_gym/Square-v0")
    try:
        env.reset(seed=0)
        inner = env.unwrapped
        rs = inner.robosuite_env
        peg = np.array(inner.sim.data.body_xpos[rs.peg1_body_id])
        table_z = rs.table_offset[2]
        inner.set_object_pose("SquareNut", [peg[0], peg[1], table_z + 0.02])
        assert inner.is_success()
        inner.set_object_pose("SquareNut", [peg[0] + 0.04, peg[1], table_z + 0.02])
        assert not inner.is_success()
    finally:
        env.close()


# --------------------------------------------------------------------------- time limit


def test_horizon_is_truncation_not_termination() -> None:
    env = gym.make("kdpe_gym/Lift-v0", max_episode_steps=3)
    try:
        env.reset(seed=0)
        hold = env.unwrapped.hold_action()
        results = [env.step(hold)[2:4] for _ in range(3)]
        assert results == [(False, False), (False, False), (False, True)]
    finally:
        env.close()


# --------------------------------------------------------------------------- actions


def test_abs_and_delta_modes_reach_the_same_pose(lift: gym.Env, lift_delta: gym.Env) -> None:
    lift.reset(seed=5)
    lift_delta.reset(seed=5)
    target = lift.unwrapped.hold_action()
    target[:3] += [0.06, -0.04, 0.05]
    start_rotation = lift.unwrapped.eef_pose()[1]
    for _ in range(40):
        lift.step(target)
        position, _ = lift_delta.unwrapped.eef_pose()
        delta = np.zeros(7, dtype=np.float32)
        delta[:3] = np.clip((target[:3] - position) / 0.05, -1, 1)
        delta[6] = -1
        lift_delta.step(delta)
    pos_abs, rot_abs = lift.unwrapped.eef_pose()
    pos_delta, rot_delta = lift_delta.unwrapped.eef_pose()
    np.testing.assert_allclose(pos_abs, target[:3], atol=5e-3)
    np.testing.assert_allclose(pos_delta, pos_abs, atol=5e-3)
    np.testing.assert_allclose(rot_abs, start_rotation, atol=0.05)
    np.testing.assert_allclose(rot_delta, rot_abs, atol=0.05)


def test_bad_actions_raise_value_error(lift: gym.Env) -> None:
    lift.reset(seed=0)
    hold = lift.unwrapped.hold_action()
    with pytest.raises(ValueError, match="shape"):
        lift.step(hold[:7])
    bad = hold.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="NaN or inf at indices \\[4\\]"):
        lift.step(bad)
    degenerate = hold.copy()
    degenerate[3:9] = [1, 0, 0, 2, 0, 0]  # parallel vectors
    with pytest.raises(ValueError, match="degenerate"):
        lift.step(degenerate)


def test_out_of_workspace_positions_are_clipped(lift: gym.Env) -> None:
    inner = lift.unwrapped
    far = inner.hold_action()
    far[:3] = [5.0, -5.0, 0.0]
    command = inner.robosuite_action(far)
    np.testing.assert_allclose(
        command[:3],
        [inner.task.workspace_high[0], inner.task.workspace_low[1], inner.task.workspace_low[2]],
    )


def test_rot6d_uses_rows_of_the_rotation_matrix(lift: gym.Env) -> None:
    inner = lift.unwrapped
    action = inner.hold_action()
    action[3:9] = [0, 1, 0, -1, 0, 0]  # rows of Rz(-90°): R = [[0,1,0],[-1,0,0],[0,0,1]]
    np.testing.assert_allclose(inner.robosuite_action(action)[3:6], [0, 0, -np.pi / 2], atol=1e-9)


def test_fast_rotation_vector_matches_the_project_helper() -> None:
    rng = np.random.default_rng(0)
    rotvecs = rng.normal(size=(50, 3))
    rotvecs *= (rng.uniform(0, np.pi, 50) / np.linalg.norm(rotvecs, axis=1))[:, None]
    for rotation in axis_angle_to_matrix(rotvecs):
        fast = RobosuiteTaskEnv._rotation_vector(rotation)
        np.testing.assert_allclose(fast, matrix_to_axis_angle(rotation), atol=1e-9)


# --------------------------------------------------------------------------- errors


def test_instability_ends_the_episode_with_an_error(lift: gym.Env) -> None:
    obs, _ = lift.reset(seed=0)
    inner = lift.unwrapped
    _, qvel = inner.get_sim_state()
    qvel[:] = 1e12
    inner.set_sim_state(qvel=qvel)
    obs, reward, terminated, truncated, info = lift.step(inner.hold_action())
    assert terminated and not truncated and reward == 0.0
    assert "unstable" in info["error"] and info["is_success"] is False
    assert lift.observation_space.contains(obs)
    with pytest.raises(RuntimeError, match="reset"):
        lift.step(inner.hold_action())
    lift.reset(seed=0)  # recovers


def test_constructor_rejects_unknown_options() -> None:
    with pytest.raises(ValueError, match="obs_mode"):
        RobosuiteTaskEnv("Lift", obs_mode="rgb")
    with pytest.raises(ValueError, match="action_mode"):
        RobosuiteTaskEnv("Lift", action_mode="joint")
    with pytest.raises(ValueError, match="render_mode"):
        RobosuiteTaskEnv("Lift", render_mode="human")


# --------------------------------------------------------------------------- images


@pytest.fixture(scope="module")
def lift_images() -> Iterator[gym.Env]:
    env = gym.make("kdpe_gym/Lift-v0", obs_mode="both", render_mode="rgb_array")
    yield env
    env.close()


def test_image_observations_and_render(lift_images: gym.Env) -> None:
    obs, _ = lift_images.reset(seed=0)
    for key in ("agentview_image", "robot0_eye_in_hand_image"):
        assert obs[key].shape == (84, 84, 3) and obs[key].dtype == np.uint8
        assert obs[key].std() > 1.0
    assert lift_images.observation_space.contains(obs)
    frame = lift_images.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    # Upright: in agentview the table (bottom) is brighter than the dark background (top rows).
    assert frame[-40:].mean() > frame[:20].mean()


def test_color_shift_changes_object_pixels_not_the_simulation(lift_images: gym.Env) -> None:
    shifted = gym.make("kdpe_gym/Lift-ColorShift-v0", obs_mode="both")
    try:
        obs_a, obs_b = assert_same_simulation(lift_images, shifted, seed=4)
        diff = np.abs(obs_a["agentview_image"].astype(int) - obs_b["agentview_image"].astype(int))
        changed = diff.sum(-1) > 6
        # Only the cube's pixels change (it is ~25 px of the 84x84 agentview image); the
        # thesis colour is close to the texture's mean, so the change is subtle but certain.
        assert 5 < changed.sum() < 0.02 * changed.size
        rows, cols = np.nonzero(changed)
        assert rows.max() - rows.min() < 12 and cols.max() - cols.min() < 12
        model = shifted.unwrapped.sim.model
        geom = model.geom_name2id("cube_g0_vis")
        material = model.geom_matid[geom]
        assert model.mat_texid[material].max() < 0  # texture removed
        assert model.geom_rgba[geom].tolist() != [1.0, 0.0, 0.0, 1.0]
    finally:
        shifted.close()


def test_color_shift_survives_resets() -> None:
    env = gym.make("kdpe_gym/Square-ColorShift-v0")
    try:
        for seed in (0, 1):
            env.reset(seed=seed)
            model = env.unwrapped.sim.model
            material = model.geom_matid[model.geom_name2id("SquareNut_g0_visual")]
            assert model.mat_texid[material].max() < 0
    finally:
        env.close()
