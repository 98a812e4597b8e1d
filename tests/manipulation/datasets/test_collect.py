"""kdpe-gym collect: CLI, reproducibility, resume after an interruption, refusals, export."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from kdpe_gym.cli import main
from kdpe_gym.manipulation.datasets import collect as collect_module
from kdpe_gym.manipulation.datasets.collect import (
    STAGING,
    CollectionConfig,
    CollectionError,
    collect,
)
from kdpe_gym.manipulation.datasets.experts.operators import operator_named
from kdpe_gym.manipulation.datasets.experts.rollout import make_env, run_expert
from kdpe_gym.manipulation.datasets.lerobot_io import (
    DatasetError,
    is_complete,
    load_episodes,
    open_dataset,
)

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

CONFIG = CollectionConfig(task="Lift", profile="mh", episodes=4, seed=10)


def collect_argv(out: Path, *extra: str) -> list[str]:
    """``kdpe-gym collect`` of :data:`CONFIG` into ``out`` without a progress bar, + ``extra``."""
    return [
        "collect",
        *("--task", CONFIG.task, "--profile", CONFIG.profile),
        *("--episodes", str(CONFIG.episodes), "--seed", str(CONFIG.seed)),
        *("--out", str(out), "--quiet", *extra),
    ]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("collect") / "lift_mh"
    code = main(collect_argv(out))
    assert code == 0
    return out


def test_collect_writes_a_complete_lerobot_dataset(uninterrupted: Path) -> None:
    assert is_complete(uninterrupted)
    assert not (uninterrupted / STAGING).exists()
    ds = open_dataset(uninterrupted)
    assert ds.num_episodes == 4
    assert ds.fps == 20
    assert ds.features["action"]["shape"] == (10,)
    assert ds.features["observation.environment_state"]["names"][:3] == [
        "cube_pos_0",
        "cube_pos_1",
        "cube_pos_2",
    ]
    episodes = load_episodes(uninterrupted)
    assert [e.info.operator for e in episodes] == ["better_1", "better_2", "okay_1", "okay_2"]
    assert [e.info.skill_tier for e in episodes] == ["better", "better", "okay", "okay"]
    assert open_dataset(uninterrupted, filters="okay").episodes == [2, 3]


def test_each_demo_is_reproducible_from_operator_and_seed(uninterrupted: Path) -> None:
    episode = load_episodes(uninterrupted)[2]
    env = make_env("Lift", horizon=500)
    rollout = run_expert(env, "Lift", operator_named(episode.info.operator), episode.info.seed)
    env.close()
    assert rollout.success
    np.testing.assert_array_equal(rollout.actions, episode.action)
    np.testing.assert_array_equal(rollout.sim_states, episode.sim_state)
    np.testing.assert_array_equal(rollout.observations["object"], episode.environment_state)


def test_resume_after_interruption_gives_the_same_dataset(
    uninterrupted: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from kdpe_gym.manipulation.datasets.experts import rollout as rollout_module

    real = rollout_module.run_expert
    calls = {"n": 0}

    def interrupt_third(*args: object, **kwargs: object) -> object:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    out = tmp_path / "lift_mh"
    monkeypatch.setattr(rollout_module, "run_expert", interrupt_third)
    code = main(collect_argv(out))
    assert code == 130
    assert len(list((out / STAGING).glob("*.npz"))) == 2
    assert not is_complete(out)
    with pytest.raises(DatasetError, match="--resume"):
        open_dataset(out)
    monkeypatch.setattr(rollout_module, "run_expert", real)
    assert main(collect_argv(out)) == 2  # refused without --resume
    assert main(collect_argv(out, "--resume")) == 0
    resumed, full = load_episodes(out), load_episodes(uninterrupted)
    assert len(resumed) == len(full)
    for a, b in zip(resumed, full, strict=True):
        assert a.info == b.info
        np.testing.assert_array_equal(a.action, b.action)
        np.testing.assert_array_equal(a.state, b.state)
        np.testing.assert_array_equal(a.sim_state, b.sim_state)


def test_resume_with_other_parameters_is_refused(uninterrupted: Path) -> None:
    other = CollectionConfig(task="Lift", profile="mh", episodes=4, seed=11)
    with pytest.raises(CollectionError, match=r"parameters differ.*'seed': \(10, 11\)"):
        collect(other, uninterrupted, resume=True, progress=False)
    # Same parameters: already complete, nothing to do.
    assert collect(CONFIG, uninterrupted, resume=True, progress=False) == uninterrupted


def test_overwrite_replaces_and_bad_names_are_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "taken"
    out.mkdir()
    (out / "old.txt").write_text("old")
    one_demo = ["collect", "--task", "Lift", "--episodes", "1", "--out", str(out), "--quiet"]
    assert main(one_demo) == 2
    assert "--resume" in capsys.readouterr().err and (out / "old.txt").exists()
    assert main([*one_demo, "--overwrite"]) == 0
    assert is_complete(out) and not (out / "old.txt").exists()
    assert main(["collect", "--task", "Juggle", "--out", str(tmp_path / "j"), "--quiet"]) == 2
    assert "unknown task 'Juggle'" in capsys.readouterr().err
    assert not (tmp_path / "j").exists()


def test_failing_expert_exhausts_its_budget(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from kdpe_gym.manipulation.datasets.experts import rollout as rollout_module

    real = rollout_module.run_expert

    def always_fail(*args: object, **kwargs: object) -> object:
        result = real(*args, **kwargs)
        result.success = False
        return result

    monkeypatch.setattr(rollout_module, "run_expert", always_fail)
    config = CollectionConfig(task="Lift", profile="ph", episodes=1, max_attempts=2)
    with pytest.raises(CollectionError, match="only 0 successful demos in 2 attempts"):
        collect(config, tmp_path / "f", progress=False)
    assert not is_complete(tmp_path / "f")
    assert collect_module.STATE_FILE in {p.name for p in (tmp_path / "f").iterdir()}
    cli = ["collect", "--task", "Lift", "--episodes", "1", "--out", str(tmp_path / "g")]
    assert main([*cli, "--max-attempts", "1", "--quiet"]) != 0
    assert "only 0 successful demos in 1 attempts (budget 1)" in capsys.readouterr().err


def test_export_of_collected_demos_in_robomimic_layout(uninterrupted: Path, tmp_path: Path) -> None:
    out = tmp_path / "lift_mh.hdf5"
    assert main(["export", "robomimic", str(uninterrupted), "--out", str(out)]) == 0
    episodes = load_episodes(uninterrupted)
    with h5py.File(out) as f:
        assert sorted(f["data"]) == [f"demo_{i}" for i in range(4)]
        assert set(f["mask"]) == {"better", "okay"}
        demo = f["data/demo_1"]
        assert demo["actions"].shape == (len(episodes[1]), 7)
        np.testing.assert_allclose(demo["actions_abs"][:, :3], episodes[1].action[:, :3])
        np.testing.assert_array_equal(demo["states"][()], episodes[1].sim_state)
        assert set(demo["obs"]) == {
            "robot0_eef_pos",
            "robot0_eef_quat",
            "robot0_gripper_qpos",
            "object",
        }
    assert main(["export", "robomimic", str(uninterrupted), "--out", str(out)]) == 2
