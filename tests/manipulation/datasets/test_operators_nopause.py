"""mh operators without pauses: same behaviour otherwise, no hesitation, successful demos, and
the ``kdpe-gym collect --no-pauses`` flag."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

from kdpe_gym.cli import main
from kdpe_gym.manipulation.datasets.collect import STATE_FILE, CollectionConfig
from kdpe_gym.manipulation.datasets.experts.operators import (
    MH_OPERATORS,
    NO_PAUSE_FILTER,
    PH_OPERATOR,
    operator_named,
    operators,
)
from kdpe_gym.manipulation.datasets.experts.rollout import default_horizon, make_env, run_expert
from kdpe_gym.manipulation.datasets.experts.waypoints import OPEN, Waypoint
from kdpe_gym.manipulation.datasets.lerobot_io import load_episodes, open_dataset, read_marker
from kdpe_gym.manipulation.datasets.quality import mean_jerk
from tests.manipulation.datasets.ideal_hand import steps_to_reach

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")


def test_no_pause_operators_differ_from_the_originals_only_in_pauses() -> None:
    calm = operators("mh", pauses=False)
    assert operators("mh") == MH_OPERATORS and all(op.pauses for op in MH_OPERATORS)
    assert len(calm) == 6 and not any(op.pauses for op in calm)
    for original, no_pause in zip(MH_OPERATORS, calm, strict=True):
        kept = {f.name for f in dataclasses.fields(original)} - {"pause_prob", "pause_steps"}
        for name in kept:
            assert getattr(no_pause, name) == getattr(original, name), name
        assert no_pause.pause_prob == 0.0 and no_pause.pause_steps == (0, 0)
    assert operators("ph", pauses=False) == (PH_OPERATOR,)


THREE_CM = Waypoint(np.array([0.03, 0.0, 0.0]), np.eye(3), OPEN, steady=True)
"""One waypoint 3 cm away before which an operator may hesitate."""


def test_a_no_pause_operator_never_hesitates_before_a_waypoint() -> None:
    worse = operator_named("worse_2")
    moving = 5  # 0.03 m at worse_2's 0.006 m per step
    paused = [steps_to_reach(worse, THREE_CM, s) for s in range(40)]
    calm = [steps_to_reach(worse.without_pauses(), THREE_CM, s) for s in range(40)]
    assert set(calm) == {moving}
    assert max(paused) >= moving + 8  # worse_2 pauses 8-30 steps when it hesitates


@pytest.fixture(scope="module")
def lift_env():
    env = make_env("Lift", horizon=default_horizon("Lift", "mh"))
    yield env
    env.close()


@pytest.mark.slow
def test_no_pause_lift_demos_succeed_keep_the_jitter_and_are_shorter(lift_env) -> None:
    calm = {op.name: op for op in operators("mh", pauses=False)}
    lengths: dict[str, list[int]] = {"paused": [], "calm": []}
    for seed in range(2):
        for name in ("worse_1", "worse_2"):
            paused_demo = run_expert(lift_env, "Lift", operator_named(name), seed)
            calm_demo = run_expert(lift_env, "Lift", calm[name], seed)
            assert paused_demo.success and calm_demo.success, (name, seed)
            lengths["paused"].append(len(paused_demo))
            lengths["calm"].append(len(calm_demo))
            ph = run_expert(lift_env, "Lift", PH_OPERATOR, seed)
            assert mean_jerk(calm_demo.actions[:, :3]) > 3 * mean_jerk(ph.actions[:, :3])
    assert np.mean(lengths["calm"]) < np.mean(lengths["paused"])


def test_collect_no_pauses_flag_tags_the_episodes(tmp_path: Path) -> None:
    out = tmp_path / "lift_mh_nopause"
    args = ["collect", "--task", "Lift", "--profile", "mh", "--episodes", "2", "--seed", "3"]
    assert main([*args, "--no-pauses", "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / STATE_FILE).read_text())["pauses"] is False
    assert read_marker(out)["collection"]["pauses"] is False
    episodes = load_episodes(out)
    assert [e.info.filters for e in episodes] == [(NO_PAUSE_FILTER,)] * 2
    assert [e.info.operator for e in episodes] == ["better_1", "better_2"]
    assert open_dataset(out, filters=NO_PAUSE_FILTER).episodes == [0, 1]
    calm = operator_named("better_1").without_pauses()
    env = make_env("Lift", horizon=default_horizon("Lift", "mh"))
    rollout = run_expert(env, "Lift", calm, episodes[0].info.seed)
    env.close()
    np.testing.assert_array_equal(rollout.actions, episodes[0].action)


def test_default_collection_config_keeps_its_json() -> None:
    config = CollectionConfig(task="Lift", profile="mh", episodes=4, seed=10)
    assert "pauses" not in config.to_json()
    assert CollectionConfig.from_json(config.to_json()) == config
    calm = dataclasses.replace(config, pauses=False)
    assert calm.to_json()["pauses"] is False
    assert CollectionConfig.from_json(calm.to_json()) == calm
