"""The package survives a normal install: the wheel holds every module, and installed from it
(no editable finder, outside the repository) the command line and every family import.

The editable install every other test runs on finds modules in the source tree whether or not
packaging would ship them; this test builds the wheel the way a user's ``pip install`` does and
runs from that copy alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "kdpe_gym"

CHECK = """
import sys, pathlib
target = pathlib.Path(sys.argv[1]).resolve()
import kdpe_gym
import kdpe_gym.cli, kdpe_gym.benchmark.runner, kdpe_gym.viz
import kdpe_gym.manipulation, kdpe_gym.grasping, kdpe_gym.grasping.completion, kdpe_gym.retrieval
from kdpe_gym.contracts.family import FAMILY_SPECS
from kdpe_gym.grasping import plan_grasps, PlannerConfig
from kdpe_gym.grasping.completion.models import hyper
from kdpe_gym.retrieval import load_conconchi
assert sorted(FAMILY_SPECS) == ["grasping", "manipulation", "retrieval"], sorted(FAMILY_SPECS)
outside = [m.__name__ for m in list(sys.modules.values())
           if m.__name__.startswith("kdpe_gym") and getattr(m, "__file__", None)
           and not pathlib.Path(m.__file__).resolve().is_relative_to(target)]
assert not outside, outside
assert (target / "kdpe_gym" / "py.typed").is_file()
print("imported", sum(n.startswith("kdpe_gym") for n in sys.modules), "modules from", target)
"""


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
    subprocess.run([*cmd, "-w", str(out), str(ROOT)], check=True, cwd=out)
    (path,) = out.glob("kdpe_gym-*.whl")
    return path


@pytest.mark.slow
def test_the_wheel_holds_every_module_and_the_type_marker(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        p.relative_to(ROOT).as_posix()
        for p in PACKAGE.rglob("*.py")
        if "__pycache__" not in p.parts
    }
    missing = sorted(expected - names)
    assert not missing, f"{len(missing)} modules are not in the wheel: {missing[:10]}"
    assert "kdpe_gym/py.typed" in names
    import kdpe_gym

    assert wheel.name.startswith(f"kdpe_gym-{kdpe_gym.__version__}-")


@pytest.mark.slow
def test_installed_from_the_wheel_the_cli_and_every_family_work(
    wheel: Path, tmp_path: Path
) -> None:
    target = tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target)]
    subprocess.run([*pip, str(wheel)], check=True, cwd=tmp_path)
    env = {**os.environ, "PYTHONPATH": str(target), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = {"cwd": tmp_path, "env": env, "capture_output": True, "text": True, "timeout": 300}
    done = subprocess.run([sys.executable, "-c", CHECK, str(target)], **run)
    assert done.returncode == 0, done.stderr[-3000:]
    assert str(target.resolve()) in done.stdout
    script = target / "bin" / "kdpe-gym"
    done = subprocess.run([sys.executable, str(script), "--help"], **run)
    assert done.returncode == 0, done.stderr[-3000:]
    for command in ("collect", "train", "bench", "view", "retrieval-data", "completion-data"):
        assert command in done.stdout
