"""``collect``, ``convert robomimic`` and ``export robomimic`` refuse bad input with one line."""

from __future__ import annotations

from pathlib import Path

import h5py
import pytest

from kdpe_gym.cli import main
from tests.manipulation.training.synthetic_data import make_dataset
from tests.refusals import refused


@pytest.mark.parametrize("content", [b"garbage\n", bytes(range(256)) * 8, b""])
def test_convert_a_corrupt_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes
) -> None:
    corrupt = tmp_path / "lift.hdf5"
    corrupt.write_bytes(content)
    line = refused(["convert", "robomimic", str(corrupt), "--out", str(tmp_path / "ds")], capsys)
    assert f"{corrupt} is not a readable HDF5 file" in line
    assert not (tmp_path / "ds").exists()


def test_convert_keeps_the_output_when_the_input_is_bad(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "notes.txt").write_text("mine")
    corrupt = tmp_path / "lift.hdf5"
    corrupt.write_bytes(b"garbage")
    argv = ["convert", "robomimic", str(corrupt), "--out", str(tmp_path / "ds"), "--overwrite"]
    refused(argv, capsys)
    assert (tmp_path / "ds" / "notes.txt").read_text() == "mine"


def test_convert_a_missing_or_foreign_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nope.hdf5"
    line = refused(["convert", "robomimic", str(missing), "--out", str(tmp_path / "a")], capsys)
    assert "nope.hdf5 does not exist" in line
    foreign = tmp_path / "other.hdf5"
    with h5py.File(foreign, "w") as f:
        f.create_group("stuff")
    line = refused(["convert", "robomimic", str(foreign), "--out", str(tmp_path / "b")], capsys)
    assert "no 'data' group" in line


def test_export_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = refused(
        ["export", "robomimic", "/nonexistent", "--out", str(tmp_path / "x.hdf5")], capsys
    )
    assert "dataset folder /nonexistent does not exist" in line
    (tmp_path / "half").mkdir()
    line = refused(
        ["export", "robomimic", str(tmp_path / "half"), "--out", str(tmp_path / "x.hdf5")], capsys
    )
    assert "is not a complete kdpe-gym dataset" in line
    dataset = make_dataset(tmp_path / "ds", episodes=2, length=5)
    capsys.readouterr()  # the dataset writer's own progress output
    (tmp_path / "x.hdf5").write_bytes(b"")
    line = refused(["export", "robomimic", str(dataset), "--out", str(tmp_path / "x.hdf5")], capsys)
    assert "exists; pass --overwrite" in line


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--task", "Nope"], "unknown task 'Nope'"),
        (["--task", "Lift", "--episodes", "0"], "--episodes must be >= 1, got 0"),
        (["--task", "Lift", "--seed", "-1"], "--seed must be >= 0, got -1"),
        (["--task", "Lift", "--images", "--image-size", "0"], "--image-size must be >= 8, got 0"),
        (["--task", "Lift", "--horizon", "0"], "--horizon must be >= 1, got 0"),
        (["--task", "Lift", "--max-attempts", "0"], "--max-attempts must be >= 1, got 0"),
        (["--task", "Lift", "--profile", "ph", "--resume"], "nothing to resume"),
    ],
)
def test_collect_bad_arguments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    line = refused(["collect", "--out", str(tmp_path / "ds"), "--quiet", *extra], capsys)
    assert message in line


def test_collect_refuses_a_taken_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "file").write_text("mine")
    line = refused(["collect", "--task", "Lift", "--out", str(tmp_path / "file")], capsys)
    assert "is a file; pass a folder" in line
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    line = refused(["collect", "--task", "Lift", "--out", str(tmp_path / "taken")], capsys)
    assert "already exists and is not empty; pass --resume" in line
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"


def test_collect_an_unknown_camera(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["collect", "--task", "Lift", "--images", "--cameras", "nocam", "--episodes", "1"]
    code = main([*argv, "--out", str(tmp_path / "ds"), "--quiet"])
    captured = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in captured.err
    ours = [line for line in captured.err.splitlines() if line.startswith("kdpe-gym collect")]
    assert ours == [
        "kdpe-gym collect: error: task Lift has no camera 'nocam' (robosuite: Current sensor for "
        "observable nocam_image is invalid.); its default cameras are "
        "['agentview', 'robot0_eye_in_hand']"
    ]
