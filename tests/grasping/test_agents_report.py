"""The grasp agents (partial view, oracle) through gym.make, their builders and fallbacks, and
the grasping report on plain record dicts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.contracts.agent import Agent, AgentContext
from kdpe_gym.grasping import OracleGrasp, PartialViewGrasp, PlannerConfig, empty_grasp
from kdpe_gym.grasping.agents import build_oracle, build_partial
from kdpe_gym.grasping.gripper import PANDA, ROBOTIQ_85
from kdpe_gym.grasping.success import (
    RECORD_INFO_KEYS,
    cell_text,
    paired_table,
    report_markdown,
    report_plots,
)
from tests.grasping.conftest import box_set  # noqa: F401  (fixture)

ENV_ID = "kdpe_gym/GraspPartialView-v0"
FAST = {"num_samples": 60}


def test_agents_have_the_agent_shape() -> None:
    env = gym.make(ENV_ID)
    assert isinstance(PartialViewGrasp(), Agent)
    assert isinstance(OracleGrasp(env), Agent)
    with pytest.raises(ValueError, match="env"):
        OracleGrasp(None)


def test_oracle_and_partial_view_grasp_an_upright_box_on_any_cpu(box_set) -> None:  # noqa: F811
    """Both agents grasp the box. The partial view's first choice is a deep top-down grasp, and
    every deep top-down grasp in its top ten holds the box. The best-scoring shallow candidate,
    a tilted pinch of the near top edge that the depth rule ranks after them, collides, and only
    with geometry the camera cannot see: the reason for the rule. ``test_cpu_portability``
    re-runs this under other kernels."""
    env = gym.make(ENV_ID, objects=box_set)
    outcomes = {}
    for agent in (OracleGrasp(env, PlannerConfig(**FAST)), PartialViewGrasp(PlannerConfig(**FAST))):
        obs, info = env.reset(seed=0, options={"model_index": 0, "view_index": 0})
        agent.reset(seed=0, info=info)
        action, state = agent.predict(obs)
        assert action.shape == (10,) and action.dtype == np.float32 and state is None
        assert env.action_space.contains(action)
        *_, final = env.step(action)
        outcomes[type(agent).__name__] = final["outcome"]
        stats = agent.episode_stats()
        assert stats["planned"] == 1 and stats["candidates"] > 0 and stats["plan_time"] > 0
    assert outcomes == {"OracleGrasp": "success", "PartialViewGrasp": "success"}, outcomes
    partial = agent.candidates
    min_depth = agent.config.min_depth
    assert partial[0].depth >= min_depth
    assert np.allclose(partial[0].approach, [0, 0, -1], atol=1e-6)
    top_down = [
        c
        for c in partial[:10]
        if np.allclose(c.approach, [0, 0, -1], atol=1e-6) and c.depth >= min_depth
    ]
    assert len(top_down) >= 5
    for candidate in top_down:
        env.reset(seed=0, options={"model_index": 0, "view_index": 0})
        *_, final = env.step(candidate.action())
        assert final["outcome"] == "success", (candidate, final["outcome"])
    # The pinch passes a finger through the box's +x face, which the camera (at x = 0) sees
    # edge-on: no observed point lies in that finger's lane, ground-truth points do.
    by_score = PartialViewGrasp(PlannerConfig(**FAST, min_depth=0.0))
    by_score.reset(seed=0, info=info)
    by_score.predict(obs)
    pinch = by_score.candidates[0]
    assert pinch.score > partial[0].score and pinch.depth < min_depth
    assert pinch.approach[2] < -0.5 and not np.allclose(pinch.approach, [0, 0, -1], atol=0.1)
    env.reset(seed=0, options={"model_index": 0, "view_index": 0})
    *_, final = env.step(pinch.action())
    assert final["outcome"] == "collision"
    env.reset(seed=0, options={"model_index": 0, "view_index": 0})
    seen = obs["points"][np.isfinite(obs["points"]).all(axis=1)]
    hidden = env.unwrapped.ground_truth_points(20000)
    assert _in_finger_lanes(seen, pinch).sum() == 0
    assert _in_finger_lanes(hidden, pinch).sum() > 50


def _in_finger_lanes(points: np.ndarray, candidate) -> np.ndarray:
    """Which points lie in the planner's finger lanes of ``candidate`` (in front of the palm)."""
    hand = ROBOTIQ_85.geometry
    q = (points - candidate.centre) @ candidate.rotation
    ay = np.abs(q[:, 1])
    return (
        (ay >= candidate.width / 2)
        & (ay <= candidate.width / 2 + hand.finger_width)
        & (np.abs(q[:, 2]) < hand.finger_half_height)
        & (q[:, 0] <= hand.centre_from_tip())
        & (q[:, 0] >= hand.centre_from_tip() - hand.finger_depth)
    )


def test_agents_plan_for_the_env_hand_and_grasp_a_box_with_the_panda(box_set) -> None:  # noqa: F811
    env = gym.make(ENV_ID, objects=box_set, hand="panda")
    oracle = OracleGrasp(env, PlannerConfig(**FAST))
    partial = PartialViewGrasp(PlannerConfig(**FAST))
    assert oracle.hand is PANDA and partial.hand is ROBOTIQ_85  # partial learns it at reset
    obs, info = env.reset(seed=0, options={"model_index": 0, "view_index": 0})
    oracle.reset(seed=0, info=info)
    *_, final = env.step(oracle.act(obs))
    assert final["outcome"] == "success", final
    assert all(c.width <= PANDA.max_width for c in oracle.candidates)
    # the partial view is not asked to succeed on this box (its narrow faces are seen edge-on
    # and its 8 cm side does not fit the 79 mm aperture), only to plan for the Panda
    obs, info = env.reset(seed=0, options={"model_index": 0, "view_index": 0})
    partial.reset(seed=0, info=info)
    assert partial.hand is PANDA
    partial.act(obs)
    assert partial.candidates and all(c.width <= PANDA.max_width for c in partial.candidates)
    partial.reset(seed=0, info={"table_height": 0.8})  # an env that does not say: the config's
    assert partial.hand is ROBOTIQ_85


def test_an_empty_cloud_is_a_recorded_failure_not_a_crash() -> None:
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=1)
    obs = {**obs, "points": np.zeros_like(obs["points"])}
    agent = PartialViewGrasp()
    agent.reset(seed=1, info=info)
    action = agent.act(obs)
    assert np.array_equal(action, empty_grasp(info["table_height"]))
    assert agent.episode_stats()["planned"] == 0
    _, reward, terminated, _, final = env.step(action)
    assert terminated and reward == 0.0 and final["outcome"] == "missed"


def test_builders_read_the_context() -> None:
    env = gym.make(ENV_ID)
    partial = build_partial(
        AgentContext("partial", options={"planner": FAST, "threads": 2}, selector_seed=3)
    )
    assert partial.config.num_samples == 60 and partial.selector_seed == 3
    oracle = build_oracle(AgentContext("oracle", env=env))
    assert oracle.env is env
    with pytest.raises(ValueError, match="privileged"):
        build_oracle(AgentContext("oracle"))
    with pytest.raises(ValueError, match="unknown planner options"):
        build_partial(AgentContext("partial", options={"planner": {"bogus": 1}}))


def _records() -> list[dict]:
    rows = []
    outcomes = ["success"] * 17 + ["collision"] * 2 + ["slipped"]
    for method, shift in (("oracle", 0), ("partial", 9)):
        for split in ("train", "holdout_views", "holdout_models"):
            for i, outcome in enumerate(outcomes[shift:] + outcomes[:shift]):
                rows.append(
                    {
                        "method": method,
                        "env_seed": i,
                        "success": outcome == "success",
                        "outcome": outcome,
                        "split": split,
                        "family": "box" if i % 2 else "mug",
                        "num_visible": 1000 + i,
                        "lift_height": 0.15 if outcome == "success" else 0.0,
                        "error": None,
                    }
                )
    rows.append({"method": "partial", "split": "train", "env_seed": 99, "error": "boom"})
    return rows


def test_report_tables_from_plain_records(tmp_path) -> None:
    assert {"outcome", "lift_height", "num_visible", "split", "family"} <= set(RECORD_INFO_KEYS)
    text = report_markdown(_records())
    assert "| Oracle (ground truth) | 85.0 [64, 95] (20) |" in text
    assert "Partial view" in text and "| mug |" in text and "| box |" in text
    assert "collision" in text and "error" in text and "boom" in text
    assert cell_text(0, 0) == "–"
    assert report_markdown([]) == "No grasping records."
    # scene by scene: oracle fails on seeds 17-19, the partial view (shifted by 9) on 8-10
    # and on the crashed seed 99, which the oracle did not run; pooled: the three splits' scenes
    rows = [line for line in text.splitlines() if line.startswith("| Oracle (ground truth) |")]
    assert (
        "| Oracle (ground truth) | Partial view | train | 20 | 85.0 | 85.0 | +0.0 | 3 / 3 |" in text
    )
    assert any("| all | 60 | 85.0 | 85.0 | +0.0 | 9 / 9 | 1 |" in line for line in rows)
    assert paired_table([r for r in _records() if r["method"] == "oracle"]) is None
    paths = report_plots(_records(), tmp_path)
    assert [p.name for p in paths] == ["grasp_success.png", "grasp_outcomes.png"]
    assert all(p.stat().st_size > 1000 for p in paths)
