"""The registry table: ids, lookups, idempotent registration, Markdown, cheap import."""

import subprocess
import sys

import gymnasium as gym
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.registry import FAMILY_ENVS, TASKS, env_table_markdown, register_envs, task_spec

EXPECTED_IDS = [
    f"kdpe_gym/{name}{suffix}"
    for name in ("Lift", "Can", "Square", "ToolHang")
    for suffix in ("-v0", "-ColorShift-v0")
]


@pytest.mark.parametrize("env_id", EXPECTED_IDS)
def test_every_id_is_registered_with_its_horizon(env_id: str) -> None:
    spec = gym.spec(env_id)
    assert spec.entry_point == "kdpe_gym.manipulation.envs.robosuite_env:RobosuiteTaskEnv"
    assert spec.max_episode_steps == (700 if "ToolHang" in env_id else 400)
    assert spec.kwargs["color_shift"] == ("ColorShift" in env_id)


def test_register_envs_is_idempotent() -> None:
    before = {k for k in gym.registry if k.startswith("kdpe_gym/")}
    register_envs()
    register_envs()
    assert {k for k in gym.registry if k.startswith("kdpe_gym/")} == before
    assert set(EXPECTED_IDS) <= before


def test_task_spec_lookup_by_name_robosuite_name_and_id() -> None:
    assert task_spec("Can").robosuite_env == "PickPlaceCan"
    assert task_spec("PickPlaceCan").name == "Can"
    assert task_spec("kdpe_gym/Square-ColorShift-v0").robosuite_env == "NutAssemblySquare"
    with pytest.raises(ValueError, match="unknown task 'Nope'"):
        task_spec("Nope")


def test_markdown_table_lists_every_id_once() -> None:
    table = env_table_markdown()
    lines = table.splitlines()
    assert len(lines) == 2 + 2 * len(TASKS) + len(FAMILY_ENVS)
    for env_id in EXPECTED_IDS:
        assert sum(f"`{env_id}`" in line for line in lines) == 1
    assert (
        "| `kdpe_gym/ToolHang-ColorShift-v0` | manipulation | `ToolHang` | 700 / 700 "
        "| frame, tool |" in table
    )
    assert "| `kdpe_gym/GraspPartialView-v0` | grasping |" in table


def test_workspace_boxes_are_well_formed() -> None:
    for spec in TASKS:
        assert all(lo < hi for lo, hi in zip(spec.workspace_low, spec.workspace_high, strict=True))


def test_import_does_not_import_robosuite() -> None:
    code = "import sys, kdpe_gym; print('robosuite' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
