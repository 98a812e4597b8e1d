"""All three MimicGen tasks: robosuite.make contract, seeding, layouts, textures, colour shift."""

import mujoco
import numpy as np
import pytest
from robosuite.environments.base import REGISTERED_ENVS

import kdpe_gym.manipulation.envs.tasks  # noqa: F401  (registers the robosuite classes)
from kdpe_gym.manipulation.envs.perturbation import ColorShift
from kdpe_gym.seeding import scoped_global_seed
from tests.manipulation.envs.tasks.headless import make_task

TASKS = ("Coffee", "StackThree", "ThreePieceAssembly")
PERTURBED_BODIES = {
    "Coffee": ("coffee_pod_",),
    "StackThree": ("cubeA_", "cubeB_", "cubeC_"),
    "ThreePieceAssembly": ("base_", "piece_1_", "piece_2_"),
}
MOVING_OBJECT = {"Coffee": "coffee_pod", "StackThree": "cubeA", "ThreePieceAssembly": "piece_1"}


def _body_name(model: mujoco.MjModel, body: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or ""


def _seeded_object_state(env, seed: int) -> np.ndarray:
    with scoped_global_seed(seed):
        obs = env.reset()
    return obs["object-state"]


def test_classes_are_registered_with_robosuite_and_the_base_is_not() -> None:
    for task in TASKS:
        assert task in REGISTERED_ENVS
    assert "TabletopTask" not in REGISTERED_ENVS


@pytest.mark.parametrize("task", TASKS)
def test_seeding_through_the_placement_samplers(task: str) -> None:
    env = make_task(task)
    try:
        first = _seeded_object_state(env, 3)
        again = _seeded_object_state(env, 3)
        other = _seeded_object_state(env, 4)
        np.testing.assert_array_equal(first, again)
        assert not np.allclose(first, other)
    finally:
        env.close()


@pytest.mark.parametrize("task", TASKS)
def test_d1_layout_is_wider_than_d0(task: str) -> None:
    spreads = {}
    for layout in ("D0", "D1"):
        env = make_task(task, layout=layout)
        try:
            body = env.obj_body_id[MOVING_OBJECT[task]]
            xy = []
            for seed in range(4):
                with scoped_global_seed(seed):
                    env.reset()
                xy.append(env.sim.data.body_xpos[body][:2].copy())
            spreads[layout] = np.ptp(np.array(xy), axis=0).max()
        finally:
            env.close()
    if task == "ThreePieceAssembly":  # D1 frees the base, the pieces keep their range
        assert spreads["D1"] > 0.0
    else:
        assert spreads["D1"] > spreads["D0"]


@pytest.mark.parametrize("task", TASKS)
def test_bad_options_raise_clear_errors(task: str) -> None:
    with pytest.raises(ValueError, match="no layout 'D9'"):
        make_task(task, layout="D9")
    with pytest.raises(ValueError, match="sparse"):
        make_task(task, reward_shaping=True)


@pytest.mark.parametrize(
    "task", ["Coffee", *(pytest.param(t, marks=pytest.mark.slow) for t in TASKS[1:])]
)
def test_camera_observations_with_robomimic_cameras(task: str) -> None:
    env = make_task(
        task,
        has_offscreen_renderer=True,
        use_camera_obs=True,
        camera_names=["agentview", "robot0_eye_in_hand"],
        camera_heights=84,
        camera_widths=84,
        horizon=700,
    )
    try:
        obs = env.reset()
        for camera in ("agentview", "robot0_eye_in_hand"):
            image = obs[f"{camera}_image"]
            assert image.shape == (84, 84, 3) and image.dtype == np.uint8
            assert image.std() > 0
        assert "agentview_full" in env.sim.model.camera_names
    finally:
        env.close()


@pytest.mark.parametrize("task", TASKS)
def test_perturbed_objects_are_textured_and_colour_shift_applies(task: str) -> None:
    env = make_task(task)
    try:
        model = env.sim.model._model
        for prefix in PERTURBED_BODIES[task]:
            visual = [
                g
                for g in range(model.ngeom)
                if _body_name(model, model.geom_bodyid[g]).startswith(prefix)
                and model.geom_contype[g] == 0
                and model.geom_conaffinity[g] == 0
            ]
            assert visual, prefix
            for g in visual:
                material = model.geom_matid[g]
                assert material >= 0 and model.mat_texid[material].max() >= 0, prefix
        shifted = ColorShift(PERTURBED_BODIES[task]).edit_xml(env.sim.model.get_xml())
        assert "_colorshift" in shifted
    finally:
        env.close()
