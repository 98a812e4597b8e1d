"""robosuite's two-cube Stack as ``kdpe_gym/Stack-v0`` and ``kdpe_gym/Stack-ColorShift-v0``.

robosuite 1.5.1's ``Stack._check_success``: cube A (red, 2 cm half side) is more than 4 cm above
the table, touches cube B (green, 2.5 cm half side), and the gripper is not grasping it.
"""

from collections.abc import Iterator

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.manipulation.envs.robosuite_env import RobosuiteTaskEnv
from kdpe_gym.registry import task_spec
from tests.manipulation.envs.env_checks import (
    assert_checkers_pass,
    assert_same_simulation,
    hold_still,
)
from tests.manipulation.envs.test_robosuite_task_env import _rollout as shared_rollout

IDS = ["kdpe_gym/Stack-v0", "kdpe_gym/Stack-ColorShift-v0"]
CUBES = ("cubeA", "cubeB")
SETTLED_SPEED = 1e-3  # m/s (or rad/s): the largest joint speed of a settled cube
DROP_GAP = 5e-4  # a placed cube starts this far above its support and falls onto it


@pytest.fixture(scope="module")
def stack() -> Iterator[gym.Env]:
    env = gym.make("kdpe_gym/Stack-v0")
    yield env
    env.close()


def _half_size(env: RobosuiteTaskEnv, cube: str) -> float:
    model = env.sim.model
    return float(model.geom_size[model.geom_name2id(f"{cube}_g0")][0])


def _table_top(env: RobosuiteTaskEnv) -> float:
    return float(env.robosuite_env.table_offset[2])


def _cube_dofs(env: RobosuiteTaskEnv) -> np.ndarray:
    model = env.sim.model
    starts = [model.jnt_dofadr[model.joint_name2id(f"{cube}_joint0")] for cube in CUBES]
    return np.concatenate([np.arange(start, start + 6) for start in starts])


def _place(env: RobosuiteTaskEnv, layout: dict[str, tuple[float, float, float]]) -> None:
    """Put each cube, upright and at rest, with its bottom face at the given (x, y, z)."""
    for cube, (x, y, bottom) in layout.items():
        env.set_object_pose(cube, [x, y, bottom + _half_size(env, cube)], [0.0, 0.0, 0.0, 1.0])
    qpos, qvel = env.get_sim_state()
    qvel[_cube_dofs(env)] = 0.0
    env.set_sim_state(qpos, qvel)


def _cube_speed(env: RobosuiteTaskEnv) -> float:
    return float(np.abs(env.get_sim_state()[1][_cube_dofs(env)]).max())


def _in_contact(env: RobosuiteTaskEnv, geom_a: str, geom_b: str) -> bool:
    data, model = env.sim.data, env.sim.model
    wanted = {model.geom_name2id(geom_a), model.geom_name2id(geom_b)}
    return any({c.geom1, c.geom2} == wanted for c in data.contact[: data.ncon])


# --------------------------------------------------------------------------- registration


def test_stack_row_and_ids() -> None:
    spec = task_spec("Stack")
    assert spec.robosuite_env == "Stack" and spec.horizon == 400
    assert spec.perturbed_bodies == ("cubeA_", "cubeB_")
    assert spec.cameras == task_spec("Lift").cameras
    assert task_spec("StackThree").name == "StackThree"  # the names do not shadow each other
    for env_id in IDS:
        registered = gym.spec(env_id)
        assert registered.max_episode_steps == 400
        assert registered.kwargs == {"task": "Stack", "color_shift": "ColorShift" in env_id}


@pytest.mark.parametrize(
    "env_id",
    [IDS[0], pytest.param(IDS[1], marks=pytest.mark.slow)],  # same class, other XML
)
def test_gymnasium_and_sb3_checkers_pass(env_id: str) -> None:
    assert_checkers_pass(env_id)


def test_observation_layout(stack: gym.Env) -> None:
    obs, info = stack.reset(seed=0)
    assert info == {"is_success": False}
    # cubeA_pos 3 | cubeA_quat 4 | cubeB_pos 3 | cubeB_quat 4 | cubeA_to_cubeB 3
    # | gripper_to_cubeA 3 | gripper_to_cubeB 3
    assert obs["object"].shape == (23,)
    assert stack.observation_space.contains(obs)
    poses = stack.unwrapped.object_poses()
    assert set(poses) == set(CUBES)
    np.testing.assert_allclose(obs["object"][:3], poses["cubeA"][0], atol=1e-6)
    np.testing.assert_allclose(obs["object"][7:10], poses["cubeB"][0], atol=1e-6)
    assert obs["object"][6] >= 0 and obs["object"][13] >= 0  # canonical quaternions (w last)


# --------------------------------------------------------------------------- seeding


def _rollout(env: gym.Env, seed: int, steps: int) -> list[dict[str, np.ndarray]]:
    return shared_rollout(env, seed, steps, action_seed=2024)


def test_same_seed_same_first_observation_and_rollout(stack: gym.Env) -> None:
    first = _rollout(stack, seed=5, steps=20)
    np.random.random(7)  # noqa: NPY002 - the caller's global stream must not matter
    second = _rollout(stack, seed=5, steps=20)
    assert len(first) == len(second) == 21
    for a, b in zip(first, second, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    # The fixed actions really moved the robot: the rollout is not trivially constant.
    assert np.linalg.norm(first[-1]["robot0_eef_pos"] - first[0]["robot0_eef_pos"]) > 1e-3


def test_different_seeds_place_the_cubes_differently(stack: gym.Env) -> None:
    layouts = []
    for seed in range(4):
        stack.reset(seed=seed)
        poses = stack.unwrapped.object_poses()
        layouts.append(np.concatenate([poses[cube][0] for cube in CUBES]))
    for i in range(len(layouts)):
        for j in range(i + 1, len(layouts)):
            for k, cube in enumerate(CUBES):
                xy_i, xy_j = layouts[i][3 * k : 3 * k + 2], layouts[j][3 * k : 3 * k + 2]
                assert np.linalg.norm(xy_i - xy_j) > 1e-3, (cube, i, j)


# --------------------------------------------------------------------------- success


def test_cube_a_resting_on_cube_b_is_a_success(stack: gym.Env) -> None:
    stack.reset(seed=0)
    env: RobosuiteTaskEnv = stack.unwrapped
    assert not env.is_success()
    x, y, _ = env.object_poses()["cubeB"][0]
    table = _table_top(env)
    top_of_b = table + 2 * _half_size(env, "cubeB")
    _place(env, {"cubeB": (x, y, table + DROP_GAP), "cubeA": (x, y, top_of_b + 2 * DROP_GAP)})
    infos, rewards, terminated = hold_still(stack, 15)
    assert infos[-1]["is_success"] is True and terminated[-1] and rewards[-1] == 1.0
    first = next(i for i, info in enumerate(infos) if info["is_success"])
    assert all(info["is_success"] for info in infos[first:])
    assert env.is_success()
    # Settled and physically resting: A on B, B on the table, the gripper nowhere near A.
    assert _cube_speed(env) < SETTLED_SPEED
    assert _in_contact(env, "cubeA_g0", "cubeB_g0")
    a_pos, a_rot = env.object_poses()["cubeA"]
    assert a_pos[2] == pytest.approx(top_of_b + _half_size(env, "cubeA"), abs=2e-3)
    np.testing.assert_allclose(a_rot, np.eye(3), atol=1e-2)
    rs = env.robosuite_env
    assert not rs._check_grasp(gripper=rs.robots[0].gripper, object_geoms=rs.cubeA)
    assert np.linalg.norm(env.eef_pose()[0] - a_pos) > 0.05


def test_cube_a_beside_cube_b_is_not_a_success(stack: gym.Env) -> None:
    """Near miss: A on the table right next to B (settled), so never lifted."""
    stack.reset(seed=0)
    env: RobosuiteTaskEnv = stack.unwrapped
    x, y, _ = env.object_poses()["cubeB"][0]
    table = _table_top(env)
    beside = _half_size(env, "cubeA") + _half_size(env, "cubeB") + DROP_GAP
    # Beside B on the side facing away from the robot (+x), clear of the arm.
    _place(env, {"cubeB": (x, y, table + DROP_GAP), "cubeA": (x + beside, y, table + DROP_GAP)})
    infos, rewards, terminated = hold_still(stack, 15)
    assert not any(info["is_success"] for info in infos)
    assert not any(terminated) and rewards[-1] == 0.0
    assert _cube_speed(env) < SETTLED_SPEED
    assert not env.is_success()


def test_cube_a_hovering_above_cube_b_is_not_a_success(stack: gym.Env) -> None:
    """Near miss (a snapshot, before it falls): A lifted right above B but not touching it."""
    stack.reset(seed=0)
    env: RobosuiteTaskEnv = stack.unwrapped
    x, y, _ = env.object_poses()["cubeB"][0]
    table = _table_top(env)
    top_of_b = table + 2 * _half_size(env, "cubeB")
    _place(env, {"cubeB": (x, y, table + DROP_GAP), "cubeA": (x, y, top_of_b + 0.01)})
    assert env.object_poses()["cubeA"][0][2] > table + 0.04  # robosuite's "lifted" margin
    assert not _in_contact(env, "cubeA_g0", "cubeB_g0")
    assert not env.is_success()


# --------------------------------------------------------------------------- colour shift


def _segmentation_ids(env: RobosuiteTaskEnv, camera: str, height: int, width: int) -> np.ndarray:
    """Geom id of every pixel of ``camera`` (upright, like the observations; -1: background)."""
    from robosuite.utils.camera_utils import get_camera_segmentation

    # robosuite's render does not make its own GL context current; with two environments in one
    # process the last one created would be drawn into.
    env.sim._render_context_offscreen.gl_ctx.make_current()
    return get_camera_segmentation(env.sim, camera, height, width)[..., 1]


def _cube_geom_ids(env: RobosuiteTaskEnv, cube: str) -> set[int]:
    model = env.sim.model
    body = model.body_name2id(f"{cube}_main")
    return {g for g in range(model.ngeom) if model.geom_bodyid[g] == body}


def test_color_shift_changes_cube_pixels_and_not_the_simulation() -> None:
    plain = gym.make("kdpe_gym/Stack-v0", obs_mode="both")
    shifted = gym.make("kdpe_gym/Stack-ColorShift-v0", obs_mode="both")
    try:
        # The simulation is identical: observations, state, and the physical model.
        obs_a, obs_b = assert_same_simulation(plain, shifted, seed=3)
        inner_a: RobosuiteTaskEnv = plain.unwrapped
        inner_b: RobosuiteTaskEnv = shifted.unwrapped
        model_a, model_b = inner_a.sim.model, inner_b.sim.model
        for field in ("body_mass", "geom_size", "geom_friction", "geom_contype"):
            np.testing.assert_array_equal(getattr(model_a, field), getattr(model_b, field))
        # Both cubes lost their wood textures.
        for cube in CUBES:
            material = model_b.geom_matid[model_b.geom_name2id(f"{cube}_g0_vis")]
            assert model_b.mat_texid[material].max() < 0, cube
            original = model_a.geom_matid[model_a.geom_name2id(f"{cube}_g0_vis")]
            assert model_a.mat_texid[original].max() >= 0, cube
        # Pixels: what changed lies on the cubes, and each cube changed.
        height, width = inner_a.image_size
        image_a = obs_a["agentview_image"].astype(int)
        image_b = obs_b["agentview_image"].astype(int)
        changed = np.abs(image_a - image_b).sum(-1) > 6
        ids = _segmentation_ids(inner_a, "agentview", height, width)
        on_cube = {cube: np.isin(ids, list(_cube_geom_ids(inner_a, cube))) for cube in CUBES}
        any_cube = on_cube["cubeA"] | on_cube["cubeB"]
        # Anti-aliased edges of a cube may blend into the next pixel: allow a 1-pixel border.
        grown = any_cube.copy()
        grown[1:] |= any_cube[:-1]
        grown[:-1] |= any_cube[1:]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        assert changed.sum() > 5
        assert not (changed & ~grown).any(), "colour shift changed pixels off the cubes"
        for cube in CUBES:
            assert on_cube[cube].any(), f"{cube} not visible in agentview"
            assert (changed & on_cube[cube]).sum() >= 0.5 * on_cube[cube].sum(), cube
    finally:
        plain.close()
        shifted.close()
