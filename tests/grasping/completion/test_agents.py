"""Completion agents: complete → plan → act, the confidence re-ranking, fallbacks, builders, and
one real episode of the grasp env with a tiny model."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from kdpe_gym.contracts.agent import Agent, AgentContext
from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.grasping.agents import empty_grasp
from kdpe_gym.grasping.completion.agents import (
    CompletionGrasp,
    ConfidenceCompletionGrasp,
    build_hyper,
    build_hyper_confidence,
)
from kdpe_gym.grasping.completion.completers import Completion
from kdpe_gym.grasping.completion.frame import NormalisedFrame
from kdpe_gym.grasping.views import NormalisedFrame as EnvFrame


class FixedCompleter:
    """Returns a fixed completion with a confidence that grows with x."""

    method = "hyper"

    def __init__(self) -> None:
        self.calls: list[int] = []

    def complete(self, partial, seed=0, frame=None) -> Completion:
        self.calls.append(seed)
        points = np.stack([np.linspace(-0.05, 0.05, 100), np.zeros(100), np.full(100, 0.8)], 1)
        confidence = np.linspace(0.86, 1.0, 100).astype(np.float32)
        frame = NormalisedFrame((0.0, 0.0, 0.8), 0.1)
        return Completion(
            points.astype(np.float32),
            frame.to_normalised(points),
            confidence,
            frame,
            {"total": 0.01},
        )


@dataclass
class FakeCandidate:
    score: float
    closing_indices: np.ndarray
    tag: int

    def action(self) -> np.ndarray:
        return np.array([0, 0, 0.8, 1, 0, 0, 0, 1, 0, 0.05 + 0.001 * self.tag], np.float32)


def fake_planner(points, viewpoint=None, table_height=None, seed=0):
    assert viewpoint is None and table_height == 0.75
    # Candidate 0 (best planner score) closes on the low-confidence end, 1 on the high one.
    return [FakeCandidate(1.0, np.arange(0, 10), 0), FakeCandidate(0.9, np.arange(90, 100), 1)]


OBS = {
    "points": np.concatenate(
        [
            np.random.default_rng(0).normal(0, 0.02, (100, 3)) + np.array([0, 0, 0.8]),
            np.zeros((20, 3)),
        ]
    ).astype(np.float32)
}


def test_completion_grasp_plans_on_the_completion() -> None:
    completer = FixedCompleter()
    agent = CompletionGrasp(completer, fake_planner)
    assert isinstance(agent, Agent)
    agent.reset(seed=7, info={"table_height": 0.75})
    action = agent.act(OBS)
    assert action[-1] == pytest.approx(0.05) and completer.calls == [7]
    stats = agent.episode_stats()
    assert (
        stats["candidates"] == 2 and not stats["no_candidate"] and stats["completed_points"] == 100
    )
    assert "jaccard" not in stats  # no env: no ground truth to score against
    predicted, state = agent.predict(OBS)
    assert np.array_equal(predicted, action) and state is None


def test_confidence_variant_prefers_the_confident_closing_region() -> None:
    agent = ConfidenceCompletionGrasp(
        FixedCompleter(), fake_planner, confidence_weight=1.0, threshold=0.85
    )
    agent.reset(seed=0, info={"table_height": 0.75})
    assert agent.act(OBS)[-1] == pytest.approx(0.051)
    assert agent.episode_stats()["chosen_confidence"] > 0.99
    weak = ConfidenceCompletionGrasp(
        FixedCompleter(), fake_planner, confidence_weight=0.01, threshold=0.85
    )
    weak.reset(seed=0, info={"table_height": 0.75})
    assert weak.act(OBS)[-1] == pytest.approx(0.05)


def test_confidence_re_ranking_keeps_the_planners_depth_tiers() -> None:
    """A deep candidate stays ahead of a shallow one whatever their confidence bonus: the
    re-ranking sorts within the planner's tiers (``planner.rank_tier``)."""

    @dataclass
    class DeepCandidate(FakeCandidate):
        depth: float = 1.0

    def tiered_planner(points, viewpoint=None, table_height=None, seed=0):
        del points, viewpoint, table_height, seed
        return [
            DeepCandidate(1.0, np.arange(0, 10), 0, 0.6),
            DeepCandidate(1.5, np.arange(90, 100), 1, 0.1),
        ]

    agent = ConfidenceCompletionGrasp(
        FixedCompleter(), tiered_planner, confidence_weight=1.0, threshold=0.85
    )
    agent.reset(seed=0, info={"table_height": 0.75})
    assert agent.act(OBS)[-1] == pytest.approx(0.05)  # the deep one, though the other scores more


def test_no_candidate_and_empty_view_fall_back_to_a_recorded_failure() -> None:
    agent = CompletionGrasp(FixedCompleter(), lambda *a, **k: [])
    agent.reset(seed=0, info={"table_height": 0.75})
    action = agent.act(OBS)
    assert agent.episode_stats()["no_candidate"]
    assert np.array_equal(action, empty_grasp(0.75))
    agent.act({"points": np.zeros((50, 3), np.float32)})
    assert agent.episode_stats()["completed_points"] == 0 and agent.episode_stats()["planned"] == 0


def test_the_default_planner_and_the_fallback_fit_the_envs_hand(monkeypatch) -> None:
    """With ``hand="panda"`` the reset info names the Panda hand: the default planner is given
    its geometry and the no-candidate grasp opens no wider than its 79 mm."""
    import kdpe_gym.grasping.planner as planner_module
    from kdpe_gym.grasping.env import decode_grasp
    from kdpe_gym.grasping.gripper import get_hand

    seen = []

    def no_candidates(points, **kwargs):
        seen.append(kwargs.get("config"))
        return []

    monkeypatch.setattr(planner_module, "plan_grasps", no_candidates)
    agent = CompletionGrasp(FixedCompleter())
    assert agent.planner is no_candidates
    agent.reset(seed=0, info={"table_height": 0.75, "hand": "panda"})
    action = agent.act(OBS)
    panda = get_hand("panda")
    assert seen[-1].hand is panda
    assert action[-1] == pytest.approx(panda.geometry.max_width) and action[-1] < 0.08
    decode_grasp(action, panda)  # the Panda env accepts it
    agent.reset(seed=0, info={"table_height": 0.75})  # no hand named: the 2F-85
    agent.act(OBS)
    assert seen[-1] is None and agent.act(OBS)[-1] == pytest.approx(0.08)


def test_builders_need_a_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(MissingInputError, match="--artifacts hyper=PATH"):
        build_hyper(AgentContext(method="hyper"))
    with pytest.raises(MissingInputError, match="train one"):
        build_hyper_confidence(AgentContext(method="hyper-confidence", artifact=str(tmp_path)))


class FrameEnv:
    """Just enough of the grasp env for the ground-truth frame option."""

    frame = EnvFrame(np.array([0.1, 0.0, 0.8]), 0.2)

    def normalised_frame(self) -> EnvFrame:
        return self.frame

    def ground_truth_points(self, count: int) -> np.ndarray:
        return np.zeros((count, 3)) + np.array([0.1, 0.0, 0.8])


class RecordingCompleter(FixedCompleter):
    def __init__(self) -> None:
        super().__init__()
        self.frames: list = []

    def complete(self, partial, seed=0, frame=None) -> Completion:
        self.frames.append(frame)
        return super().complete(partial, seed, frame)


def test_the_ground_truth_frame_option_hands_the_envs_frame_to_the_completer() -> None:
    estimated, given = RecordingCompleter(), RecordingCompleter()
    for completer, frame in ((estimated, "estimated"), (given, "ground-truth")):
        agent = CompletionGrasp(completer, fake_planner, env=FrameEnv(), frame=frame)
        agent.reset(seed=1, info={"table_height": 0.75})
        agent.act(OBS)
    assert estimated.frames == [None]
    assert given.frames == [NormalisedFrame((0.1, 0.0, 0.8), 0.2)]  # the completers' own class
    with pytest.raises(InputError, match="unknown completion frame 'world'"):
        CompletionGrasp(FixedCompleter(), fake_planner, env=FrameEnv(), frame="world")
    with pytest.raises(InputError, match="needs the in-process env"):
        CompletionGrasp(FixedCompleter(), fake_planner, frame="ground-truth")
