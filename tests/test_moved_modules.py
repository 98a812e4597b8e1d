"""The previous release's import paths keep working, with a DeprecationWarning naming the new
path, and give the very same module objects (one registry, one class per name)."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from kdpe_gym.moved_modules import MOVED, new_path


def test_every_old_prefix_maps_to_a_module_that_exists() -> None:
    for old, new in MOVED.items():
        assert importlib.util.find_spec(new) is not None, (old, new)


@pytest.mark.parametrize(
    "old,new",
    [
        ("kdpe_gym.envs.grasping.env", "kdpe_gym.grasping.env"),
        ("kdpe_gym.envs.retrieval.env", "kdpe_gym.retrieval.env"),
        ("kdpe_gym.envs.tasks.coffee", "kdpe_gym.manipulation.envs.tasks.coffee"),
        ("kdpe_gym.completion.metrics", "kdpe_gym.grasping.completion.metrics"),
        ("kdpe_gym.benchmark.statistics", "kdpe_gym.statistics"),
        ("kdpe_gym.wrappers.lerobot_plugin", "kdpe_gym.manipulation.wrappers.lerobot_plugin"),
        ("kdpe_gym.selection", None),
    ],
)
def test_new_path(old: str, new: str | None) -> None:
    assert new_path(old) == new


def test_an_old_path_warns_and_gives_the_same_module() -> None:
    code = (
        "import warnings, sys\n"
        "warnings.simplefilter('error', DeprecationWarning)\n"
        "import kdpe_gym.statistics as new\n"
        "try:\n"
        "    import kdpe_gym.benchmark.statistics\n"
        "except DeprecationWarning as w:\n"
        "    print('warned:', w)\n"
        "warnings.simplefilter('ignore', DeprecationWarning)\n"
        "from kdpe_gym.benchmark.statistics import wilson_interval\n"
        "from kdpe_gym.completion.metrics import jaccard\n"
        "import kdpe_gym.grasping.completion.metrics as m\n"
        "assert wilson_interval is new.wilson_interval and jaccard is m.jaccard\n"
        "assert sys.modules['kdpe_gym.completion.metrics'] is m\n"
        "print('same')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "warned: kdpe_gym.benchmark.statistics moved to kdpe_gym.statistics" in done.stdout
    assert "same" in done.stdout
