"""StackThree: success predicate in a built tower, near misses, cube sizes."""

from collections.abc import Iterator

import numpy as np
import pytest

from kdpe_gym.manipulation.envs.tasks.stack_three import CUBE_HALF_SIZES, StackThree
from tests.manipulation.envs.tasks.headless import make_task

TABLE_TOP = 0.8


@pytest.fixture(scope="module")
def env() -> Iterator[StackThree]:
    task = make_task("StackThree")
    yield task
    task.close()


def _arrange(env: StackThree, layout: dict[str, tuple[float, float, float]]) -> None:
    """Put each cube's centre at (x, y, height of its bottom above the table), then settle."""
    env.reset()
    for name, (x, y, bottom) in layout.items():
        half = CUBE_HALF_SIZES[name]
        joint = env.objects[name].joints[0]
        pose = [x, y, TABLE_TOP + bottom + half, 1.0, 0.0, 0.0, 0.0]
        env.sim.data.set_joint_qpos(joint, np.array(pose))
        env.sim.data.set_joint_qvel(joint, np.zeros(6))
    env.sim.forward()
    for _ in range(10):
        env.step(np.zeros(env.action_dim))


def test_cube_sizes_are_mimicgen(env: StackThree) -> None:
    for name, half in CUBE_HALF_SIZES.items():
        geom = env.sim.model.geom_name2id(env.objects[name].contact_geoms[0])
        assert env.sim.model.geom_size[geom] == pytest.approx([half] * 3)
    assert CUBE_HALF_SIZES == {"cubeA": 0.02, "cubeB": 0.025, "cubeC": 0.02}


def test_tower_b_a_c_succeeds(env: StackThree) -> None:
    _arrange(env, {"cubeB": (0.0, 0.0, 0.0), "cubeA": (0.0, 0.0, 0.05), "cubeC": (0.0, 0.0, 0.09)})
    assert env._check_a_on_b() and env._check_c_on_a()
    assert env._check_success()
    assert env.reward() == 1.0


@pytest.mark.parametrize(
    ("name", "layout"),
    [
        (
            "C on B instead of A",
            {"cubeB": (0.0, 0.0, 0.0), "cubeC": (0.0, 0.0, 0.05), "cubeA": (0.1, 0.1, 0.0)},
        ),
        (
            "A on B, C left on the table",
            {"cubeB": (0.0, 0.0, 0.0), "cubeA": (0.0, 0.0, 0.05), "cubeC": (0.1, 0.1, 0.0)},
        ),
        (
            "wrong order: B on A, C on B",
            {"cubeA": (0.0, 0.0, 0.0), "cubeB": (0.0, 0.0, 0.04), "cubeC": (0.0, 0.0, 0.09)},
        ),
        (
            "C beside A on B, touching A but not lifted",
            {"cubeB": (0.0, 0.0, 0.0), "cubeA": (0.0, 0.0, 0.05), "cubeC": (0.0, 0.0405, 0.0)},
        ),
    ],
)
def test_near_misses_fail(env: StackThree, name: str, layout: dict) -> None:
    _arrange(env, layout)
    assert not env._check_success(), name


def test_reset_keeps_cubes_apart_within_d0_bounds(env: StackThree) -> None:
    env.reset()
    positions = np.array([env.sim.data.body_xpos[env.obj_body_id[n]] for n in CUBE_HALF_SIZES])
    assert np.all(np.abs(positions[:, :2]) <= 0.10 + 1e-9)
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.linalg.norm(positions[i, :2] - positions[j, :2]) > 0.04
    assert not env._check_success()
