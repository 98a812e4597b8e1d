"""kdpe-gym view grasp: one grasp-from-partial-view episode recorded and read back."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from kdpe_gym.cli import main
from kdpe_gym.grasping.completion.training import train_completion
from kdpe_gym.viz import ScoreScale
from kdpe_gym.viz.grasp import grasp_episode_png, run_grasp_episode
from tests.grasping.completion.conftest import tiny_preset
from tests.viz.recording_reader import read_recording, unpack_colors


@pytest.fixture(scope="module")
def tiny_completion(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A HyperCompletion checkpoint trained 2 steps on the tiny primitives (wiring, not
    quality), as the completion tests train theirs. Its sampler keeps every point in the unit
    cube (τ = 0): a 2-step model is nowhere confident enough for the real τ = 0.85, and the test
    is about the colours following the confidences, not about which points pass."""
    out = tmp_path_factory.mktemp("viz_completion") / "hyper"
    preset = tiny_preset("hyper", 2)
    preset = replace(preset, sampling=replace(preset.sampling, threshold=0.0))
    return train_completion(tiny_dataset, out, preset, progress=False).out


def _pixels_near(path: Path, colors: np.ndarray, tolerance: int = 10) -> int:
    """How many pixels of the PNG are within ``tolerance`` (per channel) of one of ``colors``."""
    image = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3).astype(int)
    palette = np.unique(np.asarray(colors)[:, :3].astype(int), axis=0)
    near = np.zeros(len(image), dtype=bool)
    for color in palette:
        near |= np.abs(image - color).max(axis=1) <= tolerance
    return int(near.sum())


@pytest.mark.slow
def test_view_grasp_records_clouds_grasps_and_execution(tmp_path, capsys):
    out, png = tmp_path / "grasp.rrd", tmp_path / "grasp.png"
    args = ["view", "grasp", "--seed", "3", "--candidates", "5", "--frame-stride", "10",
            "--out", str(out), "--png", str(png)]  # fmt: skip
    assert main(args) == 0
    assert "5 candidates" in capsys.readouterr().out
    rows = read_recording(out)
    partial = np.asarray(rows["/world/object/partial"][0]["Points3D:positions"])
    truth = np.asarray(rows["/world/object/ground_truth"][0]["Points3D:positions"])
    assert len(partial) > 100 and len(truth) == 16384
    # the partial view lies on the complete surface
    assert np.median(cKDTree(truth).query(partial)[0]) < 0.005
    (candidates,) = rows["/world/grasps/candidates"]
    assert len(candidates["LineStrips3D:strips"]) == 5 * 2
    assert "/world/grasps/chosen" in rows and "/world/camera" in rows
    frames = rows["/execution/frame"]
    assert frames and [f["execution"] for f in frames] == list(range(0, 10 * len(frames), 10))
    text = rows["/grasp/info"][0]["TextDocument:text"][0]
    assert "outcome: none" not in text and "lift_height" in text
    assert png.stat().st_size > 10_000


@pytest.mark.slow
def test_view_grasp_on_a_completion_colours_it_by_confidence(tiny_completion, tmp_path, capsys):
    out, png = tmp_path / "completed.rrd", tmp_path / "completed.png"
    args = ["view", "grasp", "--seed", "3", "--completion", str(tiny_completion),
            "--candidates", "3", "--no-execute", "--out", str(out), "--png", str(png)]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    rows = read_recording(out)
    (row,) = rows["/world/object/completed"]
    points = np.asarray(row["Points3D:positions"])
    colors = unpack_colors(row["Points3D:colors"])
    assert f"{len(points)} completed, 3 candidates" in printed
    # the same episode planned here: the recorded colours are its confidences on [0, 1]
    episode = run_grasp_episode(3, completion=str(tiny_completion), execute=False, max_candidates=3)
    confidence = episode.confidence
    np.testing.assert_allclose(points, episode.completed, atol=1e-6)
    np.testing.assert_array_equal(colors, ScoreScale("confidence", 0, 1).rgba_bytes(confidence))
    # viridis' green rises with the value: the more confident a point, the greener its colour
    assert np.ptp(confidence) > 0.01 and spearmanr(confidence, colors[:, 1]).statistic > 0.95
    assert len(rows["/world/grasps/candidates"][0]["LineStrips3D:strips"]) == 3 * 2
    # the PNG draws the completion in the recording's colours; without it they are absent
    without = grasp_episode_png(
        tmp_path / "without.png", replace(episode, completed=None, confidence=None)
    )
    assert png.stat().st_size > 10_000
    assert _pixels_near(png, colors) > 200 > 10 * _pixels_near(without, colors)
