"""``kdpe-gym bench`` on the grasping family writes the grasp's execution video: the episode
guard films the reset frame and then the env's ``execution_frames`` (approach, close, lift,
hold), and the file is a readable MP4 with exactly those frames."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.cli import main
from kdpe_gym.grasping import OracleGrasp
from tests.grasping.conftest import object_pixels

ENV_ID = "kdpe_gym/GraspPartialView-v0"


def _expected_frames(record: dict) -> tuple[int, str]:
    """(frames the guard writes, outcome) of the record's episode, replayed in this process at a
    small render size (the number of frames does not depend on it)."""
    env = gym.make(ENV_ID, render_mode="rgb_array", render_size=(48, 64))
    agent = OracleGrasp(env, selector_seed=record["selector_seed"])
    obs, info = env.reset(seed=record["env_seed"])
    agent.reset(seed=record["env_seed"], info=info)
    *_, final = env.step(agent.act(obs))
    count = 1 + len(env.unwrapped.execution_frames)  # the reset frame, then the execution
    env.close()
    return count, final["outcome"]


def test_bench_writes_a_readable_execution_video(tmp_path, capsys) -> None:
    imageio = pytest.importorskip("imageio.v2")
    out = tmp_path / "run"
    argv = ["bench", "--tasks", "GraspPartialView", "--methods", "oracle", "--episodes", "1"]
    assert main([*argv, "--videos", "1", "--threads", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    (record,) = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
    assert record["error"] is None and record["video"] is not None
    path = out / record["video"]
    assert path.suffix == ".mp4" and path.stat().st_size > 0
    assert not list(path.parent.glob("*.partial.mp4"))  # written atomically

    reader = imageio.get_reader(path)
    assert reader.get_meta_data()["fps"] == pytest.approx(25.0)
    frames = np.stack([np.asarray(f) for f in reader])
    reader.close()
    expected, outcome = _expected_frames(record)
    assert outcome == record["outcome"]
    assert frames.shape == (expected, 480, 640, 3) and frames.dtype == np.uint8
    # every frame shows the object, the reset frame too (it was once filmed from a stale camera
    # pose that missed the object); the hand moves in every approach frame
    seen = object_pixels(frames)
    assert (seen.sum(axis=(1, 2)) > 500).all()
    change = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    assert (change[1:11] > 0.05).all()
    if outcome == "success":  # lifted 15 cm: the object's pixels end well above where they began
        rows = np.arange(frames.shape[1])[:, None]
        first, last = ((rows * m).sum() / m.sum() for m in (seen[0], seen[-1]))
        assert first - last > 30
