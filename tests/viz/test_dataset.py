"""Dataset views: lerobot-dataset-viz runs on our datasets; our overlay adds what it lacks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from kdpe_gym.cli import main
from kdpe_gym.viz.dataset import TIER_COLORS, load_demo_tracks
from tests.manipulation.training.synthetic_data import make_dataset
from tests.viz.recording_reader import read_recording, unpack_colors


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """4 synthetic Lift demonstrations: episodes 0, 1 ph (proficient), 2, 3 mh (better, worse)."""
    return make_dataset(tmp_path_factory.mktemp("viz_data") / "lift_demo", episodes=4, length=20)


@pytest.mark.slow
def test_lerobot_dataset_viz_saves_a_recording_of_our_dataset(dataset, tmp_path):
    out = tmp_path / "ldv"
    viz = Path(sys.executable).with_name("lerobot-dataset-viz")
    command = [
        str(viz), "--repo-id", "kdpe_gym_test/synthetic_lift", "--root", str(dataset),
        "--episode-index", "2", "--save", "1", "--output-dir", str(out), "--num-workers", "0",
    ]  # fmt: skip
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    (rrd,) = out.glob("*.rrd")
    rows = read_recording(rrd)
    assert len(rows["/action"]) == 20 and len(rows["/state"]) == 20
    assert len(rows["/action"][0]["Scalars:scalars"]) == 10


def test_tracks_carry_the_episode_metadata(dataset):
    tracks = load_demo_tracks(dataset)
    assert [t.episode_index for t in tracks] == [0, 1, 2, 3]
    assert [t.skill_tier for t in tracks] == ["proficient", "proficient", "better", "worse"]
    mh = load_demo_tracks(dataset, filters=["mh"])
    assert [t.profile for t in mh] == ["mh", "mh"]
    assert [t.episode_index for t in load_demo_tracks(dataset, seed=1)] == [1]
    assert tracks[0].eef.shape == (20, 3) and tracks[0].grip.shape == (20,)
    assert tracks[0].grip[-1] == 1.0 and tracks[0].grip[0] == -1.0


def test_view_dataset_overlays_demonstrations(dataset, tmp_path, capsys):
    out = tmp_path / "demos.rrd"
    assert main(["view", "dataset", str(dataset), "--filter", "mh", "--out", str(out)]) == 0
    assert "2 demonstrations" in capsys.readouterr().out
    rows = read_recording(out)
    paths = sorted(k for k in rows if k.endswith("/eef"))
    assert paths == ["/world/demos/lift_demo/ep002/eef", "/world/demos/lift_demo/ep003/eef"]
    colors = [tuple(unpack_colors(rows[p][0]["LineStrips3D:colors"])[0, :3]) for p in paths]
    assert colors == [TIER_COLORS["better"], TIER_COLORS["worse"]]
    np.testing.assert_allclose(
        rows[paths[0]][0]["LineStrips3D:strips"][0],
        load_demo_tracks(dataset, episodes=[2])[0].eef,
        atol=1e-6,
    )
    assert len(rows["/world/demos/lift_demo/ep003/now"]) == 20  # a marker per frame
    (info,) = rows["/demos/info"]
    assert "op0" in info["TextDocument:text"][0] and "worse" in info["TextDocument:text"][0]


def test_view_dataset_with_the_scene_of_a_seed(dataset, tmp_path):
    out = tmp_path / "scene.rrd"
    png = tmp_path / "scene.png"
    args = ["view", "dataset", str(dataset), "--seed", "0", "--scene", "--task", "Lift",
            "--no-animate", "--out", str(out), "--png", str(png)]  # fmt: skip
    assert main(args) == 0
    assert png.stat().st_size > 10_000
    rows = read_recording(out)
    assert len(rows["/world/scene/cloud"][0]["Points3D:positions"]) > 1000
    assert "/world/demos/lift_demo/ep000/now" not in rows


def test_bad_dataset_arguments(dataset, tmp_path, capsys):
    assert main(["view", "dataset", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["view", "dataset", str(dataset), "--filter", "nobody"]) == 2
    assert "unknown episode filter" in capsys.readouterr().err
    assert main(["view", "dataset", str(dataset), "--seed", "99"]) == 2
    assert "no demonstration matches" in capsys.readouterr().err
    assert main(["view", "dataset", str(dataset), "--scene", "--out", str(tmp_path / "a.rrd")]) == 2
    assert "--seed" in capsys.readouterr().err
