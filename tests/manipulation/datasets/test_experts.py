"""Scripted experts and operator profiles: success on a few seeds, reproducibility, quality."""

from __future__ import annotations

import os

import numpy as np
import pytest

from kdpe_gym.manipulation.datasets.experts import script_for
from kdpe_gym.manipulation.datasets.experts.operators import (
    MH_OPERATORS,
    PH_OPERATOR,
    operator_named,
    operators,
)
from kdpe_gym.manipulation.datasets.experts.rollout import default_horizon, make_env, run_expert
from kdpe_gym.manipulation.datasets.experts.waypoints import OPEN, Waypoint
from kdpe_gym.manipulation.datasets.quality import mean_jerk
from tests.manipulation.datasets.ideal_hand import steps_to_reach

os.environ.setdefault("MUJOCO_GL", "egl")


def test_mh_has_six_operators_in_three_tiers() -> None:
    tiers = [op.tier for op in operators("mh")]
    assert tiers == ["better", "better", "okay", "okay", "worse", "worse"]
    assert operators("ph") == (PH_OPERATOR,)
    worse, better = operator_named("worse_2"), operator_named("better_1")
    assert worse.max_step < better.max_step and worse.jitter > better.jitter
    assert worse.pause_prob > better.pause_prob and worse.regrasp_prob > better.regrasp_prob
    with pytest.raises(ValueError, match="unknown profile 'expert'"):
        operators("expert")
    with pytest.raises(ValueError, match="no scripted expert for task 'Juggle'"):
        script_for("Juggle")


@pytest.fixture(scope="module")
def lift_env():
    env = make_env("Lift", horizon=default_horizon("Lift", "mh"))
    yield env
    env.close()


@pytest.mark.parametrize("operator", [PH_OPERATOR, *MH_OPERATORS], ids=lambda op: op.name)
def test_lift_expert_succeeds_for_every_operator(lift_env, operator) -> None:
    for seed in (0, 1):
        rollout = run_expert(lift_env, "Lift", operator, seed)
        assert rollout.success, (operator.name, seed, rollout.error)
        assert rollout.actions.shape[1] == 10
        assert len(rollout) == rollout.observations["object"].shape[0]


def test_same_operator_and_seed_give_the_same_demo(lift_env) -> None:
    a = run_expert(lift_env, "Lift", operator_named("okay_2"), 7)
    b = run_expert(lift_env, "Lift", operator_named("okay_2"), 7)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.sim_states, b.sim_states)
    c = run_expert(lift_env, "Lift", operator_named("okay_2"), 8)
    assert c.actions.shape != a.actions.shape or not np.array_equal(c.actions, a.actions)


def test_mh_is_less_smooth_and_slower_than_ph(lift_env) -> None:
    ph = [run_expert(lift_env, "Lift", PH_OPERATOR, s) for s in range(3)]
    worse = [run_expert(lift_env, "Lift", op, s) for s in range(3) for op in MH_OPERATORS[4:]]
    ph_jerk = np.mean([mean_jerk(r.actions[:, :3]) for r in ph])
    worse_jerk = np.mean([mean_jerk(r.actions[:, :3]) for r in worse])
    assert worse_jerk > 3 * ph_jerk
    assert np.mean([len(r) for r in worse]) > 1.5 * np.mean([len(r) for r in ph])


def test_collection_horizons() -> None:
    # RoboMimic's rule (400 -> 500 for mh) except ToolHang, which RoboMimic has no mh for.
    assert default_horizon("Lift", "ph") == 400 and default_horizon("Lift", "mh") == 500
    assert default_horizon("Coffee", "mh") == 800
    assert default_horizon("ToolHang", "ph") == 700 and default_horizon("ToolHang", "mh") == 1400


def test_no_hesitation_before_a_continuing_waypoint() -> None:
    target = np.array([0.03, 0.0, 0.0])
    moving = 5  # 0.03 m at worse_2's 0.006 m per step
    worse = operator_named("worse_2")
    hesitant = Waypoint(target, np.eye(3), OPEN, steady=True)
    continuing = Waypoint(target, np.eye(3), OPEN, steady=True, hesitate=False)
    hesitant_steps = [steps_to_reach(worse, hesitant, s) for s in range(40)]
    continuing_steps = [steps_to_reach(worse, continuing, s) for s in range(40)]
    assert set(continuing_steps) == {moving}
    assert min(hesitant_steps) == moving
    assert max(hesitant_steps) >= moving + 8  # worse_2 pauses 8-30 steps


def test_mean_jerk_of_known_curves() -> None:
    t = np.arange(50)[:, None] / 20.0
    assert mean_jerk(np.hstack([t, 2 * t, 0 * t])) == pytest.approx(0.0, abs=1e-6)
    cubic = np.hstack([t**3, 0 * t, 0 * t])
    assert mean_jerk(cubic) == pytest.approx(6.0, rel=1e-6)
    with pytest.raises(ValueError, match=r"shape \(T, 3\)"):
        mean_jerk(np.zeros((5, 2)))


@pytest.mark.slow
@pytest.mark.parametrize(
    "task", ["Can", "Square", "Stack", "StackThree", "Coffee", "ThreePieceAssembly", "ToolHang"]
)
def test_expert_succeeds_on_a_few_seeds(task: str) -> None:
    env = make_env(task, horizon=default_horizon(task, "mh"))
    try:
        results = [
            run_expert(env, task, op, seed).success
            for seed, op in enumerate([PH_OPERATOR, PH_OPERATOR, MH_OPERATORS[0]], start=1)
        ]
    finally:
        env.close()
    assert all(results), results
