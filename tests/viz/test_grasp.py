"""kdpe-gym view grasp: one grasp-from-partial-view episode recorded and read back."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from kdpe_gym.cli import main
from tests.viz.recording_reader import read_recording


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
