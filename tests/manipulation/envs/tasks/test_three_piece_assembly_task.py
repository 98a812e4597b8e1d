"""ThreePieceAssembly: piece shapes and clearances, insertion, success and near misses."""

from collections.abc import Iterator

import numpy as np
import pytest

from kdpe_gym.manipulation.envs.tasks.objects import (
    BASE_UNIT,
    PIECE_1_UNIT,
    PIECE_2_UNIT,
    base_pattern,
    piece_1_pattern,
    piece_2_pattern,
)
from kdpe_gym.manipulation.envs.tasks.three_piece_assembly import PIECE_YAW, ThreePieceAssembly
from tests.manipulation.envs.tasks.headless import make_task

TABLE_TOP = 0.8
YAW_QUAT = [np.cos(PIECE_YAW / 2), 0.0, 0.0, np.sin(PIECE_YAW / 2)]


@pytest.fixture(scope="module")
def env() -> Iterator[ThreePieceAssembly]:
    task = make_task("ThreePieceAssembly")
    yield task
    task.close()


def _pos(env: ThreePieceAssembly, name: str) -> np.ndarray:
    return env.sim.data.body_xpos[env.obj_body_id[name]].copy()


def _put(env: ThreePieceAssembly, name: str, position: np.ndarray) -> None:
    joint = env.objects[name].joints[0]
    env.sim.data.set_joint_qpos(joint, np.concatenate([position, YAW_QUAT]))
    env.sim.data.set_joint_qvel(joint, np.zeros(6))
    env.sim.forward()


def _hold(env: ThreePieceAssembly, steps: int) -> None:
    for _ in range(steps):
        env.step(np.zeros(env.action_dim))


def _insert_piece_1(env: ThreePieceAssembly, offset: tuple[float, float]) -> np.ndarray:
    env.reset()
    _put(env, "piece_2", np.array([0.25, 0.25, TABLE_TOP + 0.1]))  # out of the way
    _put(env, "piece_1", _pos(env, "base") + np.array([offset[0], offset[1], 0.08]))
    _hold(env, 20)
    return _pos(env, "piece_1")


def test_patterns_have_mimicgen_shapes_and_clearances() -> None:
    base = np.array(base_pattern())
    assert base.shape == (1, 5, 5) and base.sum() == 16 and base[0, 1:4, 1:4].sum() == 0
    piece_1, piece_2 = np.array(piece_1_pattern()), np.array(piece_2_pattern())
    assert piece_1.shape == (3, 3, 3) and piece_1.sum() == 15
    assert piece_2.shape == (4, 3, 3) and piece_2.sum() == 22
    hole_play = (3 * 2 * BASE_UNIT - 3 * 2 * PIECE_1_UNIT) / 2
    slot_play = (2 * PIECE_2_UNIT - 2 * PIECE_1_UNIT) / 2
    assert hole_play == pytest.approx(0.006) and slot_play == pytest.approx(0.003)


def test_reset_matches_mimicgen_d0(env: ThreePieceAssembly) -> None:
    env.reset()
    assert _pos(env, "base")[:2] == pytest.approx([0.0, 0.0], abs=1e-9)
    for name in ("piece_1", "piece_2"):
        xy = _pos(env, name)[:2]
        assert np.all(np.abs(xy) <= 0.22 + 1e-9)
        quat = env.sim.data.body_xquat[env.obj_body_id[name]]
        assert abs(quat @ YAW_QUAT) == pytest.approx(1.0, abs=1e-6)
    assert (
        env.sim.model.body_mass[env.obj_body_id["base"]]
        > 50 * env.sim.model.body_mass[env.obj_body_id["piece_1"]]
    )
    assert not env._check_success()


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.005, -0.004)])
def test_piece_1_drops_through_the_hole_onto_the_table(
    env: ThreePieceAssembly, offset: tuple[float, float]
) -> None:
    piece_1 = _insert_piece_1(env, offset)
    assert piece_1[2] == pytest.approx(TABLE_TOP + 3 * PIECE_1_UNIT, abs=2e-3)
    assert env._check_piece_1_assembled()
    assert not env._check_success()


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.002, 0.003)])
def test_piece_2_fits_over_the_fin_and_completes_the_task(
    env: ThreePieceAssembly, offset: tuple[float, float]
) -> None:
    piece_1 = _insert_piece_1(env, (0.0, 0.0))
    _put(env, "piece_2", piece_1 + np.array([offset[0], offset[1], 0.1]))
    _hold(env, 20)
    drop = _pos(env, "piece_2")[2] - _pos(env, "base")[2]
    assert drop == pytest.approx(4 * PIECE_2_UNIT, abs=0.02)
    assert env._check_success()
    assert env.reward() == 1.0


def test_near_misses_fail(env: ThreePieceAssembly) -> None:
    piece_1 = _insert_piece_1(env, (0.0, 0.0))
    _put(env, "piece_2", np.array([0.2, -0.2, TABLE_TOP + 2 * 2 * PIECE_2_UNIT]))
    assert not env._check_success(), "piece 2 on the table"
    _put(env, "piece_2", piece_1 + np.array([0.0, 0.0, 0.06 + 2 * 2 * PIECE_2_UNIT]))
    assert not env._check_success(), "piece 2 above piece 1, not seated"
    _put(env, "piece_1", _pos(env, "base") + np.array([0.03, 0.0, 0.1]))
    assert not env._check_piece_1_assembled(), "piece 1 off the hole by 3 cm"
