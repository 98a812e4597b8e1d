"""Long sub-commands end a Ctrl-C with their resume message and exit 130, offline and headless."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from kdpe_gym.cli import main
from kdpe_gym.commands import INTERRUPTED, interruptible


def _interrupt(*args: object, **kwargs: object) -> None:
    raise KeyboardInterrupt


def test_interruptible_sets_defaults_and_turns_ctrl_c_into_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("HF_HUB_OFFLINE", "unset below")
    monkeypatch.delenv("HF_HUB_OFFLINE")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")  # the user's own choice is kept
    seen = {}

    def handler(args: object) -> int:
        seen.update(offline=os.environ["HF_HUB_OFFLINE"], gl=os.environ["MUJOCO_GL"])
        raise KeyboardInterrupt

    assert interruptible(handler, "interrupted: kept")(None) == INTERRUPTED == 130
    assert seen == {"offline": "1", "gl": "osmesa"}
    assert capsys.readouterr().err == "interrupted: kept\n"
    assert interruptible(lambda args: 0, "unused")(None) == 0


@pytest.mark.parametrize(
    ("argv", "module", "function", "message"),
    [
        (
            ["collect", "--task", "Lift", "--quiet"],
            "kdpe_gym.manipulation.datasets.commands",
            "collect",
            "every finished episode is kept",
        ),
        (
            ["completion-data", "--source", "primitives", "--quiet"],
            "kdpe_gym.grasping.completion.data",
            "generate_dataset",
            "finished work is kept",
        ),
        (
            ["retrieval-data", "--quiet"],
            "kdpe_gym.retrieval.synthetic",
            "generate_dataset",
            "every finished image is kept",
        ),
    ],
)
def test_an_interrupted_job_says_what_is_kept_and_exits_130(
    argv: list[str],
    module: str,
    function: str,
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(f"{module}.{function}", _interrupt)
    assert main([*argv, "--out", str(tmp_path / "out")]) == 130
    err = capsys.readouterr().err
    assert err.startswith("interrupted: ") and message in err and "--resume" in err
    assert "Traceback" not in err
