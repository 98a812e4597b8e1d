"""One real episode of ``kdpe_gym/GraspPartialView-v0`` with the completion agents (tiny models
trained for a few steps: this checks the wiring, not the quality), and the data source that
reads the env's own views."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the env ids)
from kdpe_gym.contracts.agent import AgentContext
from kdpe_gym.grasping.completion.agents import build_hyper_confidence, build_varley
from kdpe_gym.grasping.completion.grasp_source import GraspEnvSource
from kdpe_gym.grasping.completion.training import train_completion
from tests.grasping.completion.conftest import tiny_preset

ENV_ID = "kdpe_gym/GraspPartialView-v0"


def test_grasp_env_source_matches_what_the_env_shows() -> None:
    sample = GraspEnvSource(num_points=256, complete_points=1024).sample("holdout_views", 5)
    env = gym.make(ENV_ID, split="holdout_views", num_points=256)
    obs, info = env.reset(seed=5)
    assert (sample.model, sample.view) == (info["model_index"], info["view_index"])
    np.testing.assert_array_equal(sample.partial, obs["points"])
    frame = env.unwrapped.normalised_frame()
    np.testing.assert_allclose(sample.frame.center, frame.center)
    assert sample.frame.scale == pytest.approx(frame.scale)
    normalised = sample.frame.to_normalised(sample.complete)
    assert normalised.min() >= -0.5 - 1e-4 and normalised.max() <= 0.5 + 1e-4
    env.close()


@pytest.mark.slow
def test_completion_agents_run_an_episode_and_report_completion_metrics(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    checkpoints = {}
    for method in ("hyper", "varley"):
        preset = tiny_preset(method, 2).with_overrides(model=tiny_preset(method).model)
        checkpoints[method] = train_completion(
            tiny_dataset, tmp_path / method, preset, progress=False
        ).out
    env = gym.make(ENV_ID, split="train", num_points=256)
    runs = (
        (build_hyper_confidence, "hyper", "estimated"),
        (build_hyper_confidence, "hyper", "ground-truth"),  # the env's frame is float64
        (build_varley, "varley", "ground-truth"),
    )
    for builder, method, frame in runs:
        context = AgentContext(
            method=method,
            artifact=str(checkpoints[method]),
            options={"voxel_threshold": 0.3, "frame": frame},
            env=env,
        )
        agent = builder(context)
        obs, info = env.reset(seed=3)
        agent.reset(seed=3, info=info)
        action = agent.act(obs)
        assert action.shape == (10,) and action.dtype == np.float32
        _, _, terminated, _, info = env.step(action)
        assert terminated and info["outcome"] in (
            "success",
            "collision",
            "missed",
            "slipped",
            "unstable",
        )
        stats = agent.episode_stats()
        assert {"completion_seconds", "completed_points", "no_candidate"} <= set(stats)
        if stats["completed_points"]:
            assert 0.0 <= stats["jaccard"] <= 1.0
        if frame == "ground-truth":
            used, truth = agent.last_completion.frame, env.unwrapped.normalised_frame()
            assert np.array_equal(used.center, truth.center) and used.scale == truth.scale
    env.close()


@pytest.mark.slow
def test_a_completion_benchmark_is_identical_in_every_layout(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    """A grasp benchmark with a completion model gives the same records with 1 or 2 processes
    and workers, after a resume and when an episode is replayed alone (Monte-Carlo dropout and
    the sampler's start points are seeded from the episode, not from a process's history)."""
    from kdpe_gym.benchmark import BenchConfig, CheckpointSpec
    from tests.benchmark.test_reproducibility import _assert_reproducible

    preset = tiny_preset("hyper", 2).with_overrides(model=tiny_preset("hyper").model)
    model = train_completion(tiny_dataset, tmp_path / "hyper", preset, progress=False).out
    config = BenchConfig(
        tasks=(ENV_ID,),
        checkpoints=(CheckpointSpec(task=ENV_ID, quality="-", path=""),),
        methods=("hyper", "hyper-confidence"),
        episodes=3,
        videos=0,
        threads=1,
        env_kwargs={"num_points": 256},
        artifacts=(("hyper", str(model)), ("hyper-confidence", str(model))),
    )
    _assert_reproducible(config, tmp_path / "runs", [{"episode": 1, "method": "hyper"}])
