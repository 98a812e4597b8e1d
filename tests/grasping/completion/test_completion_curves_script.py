"""``benchmarks/completion_curves.py``: scores at the chosen sampling size, kept per file."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from kdpe_gym.grasping.completion.training import train_completion
from tests.grasping.completion.conftest import tiny_preset

SCRIPT = Path(__file__).parents[3] / "benchmarks" / "completion_curves.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SCRIPT.parents[1])}
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, env=env, timeout=600
    )


def test_eval_scoring_is_recorded_and_a_file_keeps_one_scoring(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    run = train_completion(
        tiny_dataset, tmp_path / "hyper", tiny_preset("hyper", 2), progress=False
    )
    out = tmp_path / "scores.json"
    common = ["--data", str(tiny_dataset), "--runs", f"a={run.out},b={run.out}", "--quiet"]
    done = _run(
        *common, "--limit", "2", "--final-limit", "2", "--scoring", "eval", "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    assert "paired difference a − other" in done.stdout
    assert "| b | +0.0000 [+0.0000, +0.0000] (n=2)" in done.stdout  # the same model
    scores = json.loads(out.read_text())
    assert scores["scoring"] == "eval" and len(scores["final"]["a/train"]) == 2
    refused = _run(*common, "--limit", "2", "--scoring", "preset", "--out", str(out))
    assert refused.returncode != 0
    assert (
        refused.stderr.strip()
        .splitlines()[-1]
        .endswith("holds --scoring eval scores; pass that or another --out")
    )
    assert json.loads(out.read_text()) == scores  # nothing lost
