"""``kdpe-gym train`` refuses bad arguments with one line and exit code 2, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.manipulation.training.synthetic_data import make_dataset
from tests.refusals import refused


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 synthetic episodes of 30 frames (120 frames: more than one batch of 64)."""
    return make_dataset(tmp_path_factory.mktemp("train_cli") / "ds")


def test_missing_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    line = refused(["train", "--dataset", "/nonexistent", "--out", str(tmp_path / "c")], capsys)
    assert "--dataset /nonexistent does not exist" in line
    assert not (tmp_path / "c").exists()


def test_folder_that_is_no_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "notes").mkdir()
    line = refused(
        ["train", "--dataset", str(tmp_path / "notes"), "--out", str(tmp_path / "c")], capsys
    )
    assert "is not a complete kdpe-gym dataset" in line


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--filter", "expert"], "--filter ['expert'] matches no episode"),
        (["--steps", "0"], "--steps must be >= 1, got 0"),
        (["--batch-size", "0"], "--batch-size must be >= 1, got 0"),
        (["--num-workers", "-1"], "--num-workers must be >= 0, got -1"),
        (["--device", "gpu"], "--device 'gpu' is not a torch device"),
        (["--batch-size", "500"], "has 120 frames, fewer than one batch of 500"),
        (["--resume"], "nothing to resume in --out"),
        (["--engine", "lerobot", "--resume"], "nothing to resume in --out"),
    ],
)
def test_bad_arguments(
    dataset: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    message: str,
) -> None:
    line = refused(
        ["train", "--dataset", str(dataset), "--out", str(tmp_path / "c"), *extra], capsys
    )
    assert message in line


def test_existing_run_needs_resume(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kdpe_gym.manipulation.training.trainer import STATE_FILE

    out = tmp_path / "run"
    out.mkdir()
    (out / STATE_FILE).write_bytes(b"")
    line = refused(["train", "--dataset", str(dataset), "--out", str(out)], capsys)
    assert "already holds a training run; pass --resume" in line
    line = refused(
        ["train", "--engine", "lerobot", "--dataset", str(dataset), "--out", str(out)], capsys
    )
    assert "already exists; pass --resume" in line


def test_cuda_requested_without_cuda(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    argv = ["train", "--dataset", str(dataset), "--out", str(tmp_path / "c"), "--device", "cuda"]
    assert "needs CUDA" in refused(argv, capsys)


def test_resume_with_more_steps_is_one_line(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The schedule is fixed by the total steps: extending a finished run is refused in one line
    that says to train into a new folder, and the run is left as it was."""
    from kdpe_gym.cli import main

    out = tmp_path / "run"
    base = ["train", "--dataset", str(dataset), "--out", str(out), "--batch-size", "8"]
    assert main([*base, "--steps", "1", "--no-progress"]) == 0
    before = (out / "model.safetensors").read_bytes()
    capsys.readouterr()
    line = refused([*base, "--steps", "2", "--resume", "--no-progress"], capsys)
    assert "steps 1 -> 2" in line and "train it into a new --out" in line
    assert (out / "model.safetensors").read_bytes() == before
