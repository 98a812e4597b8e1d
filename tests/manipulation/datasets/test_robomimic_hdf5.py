"""robomimic HDF5 conversion: delta -> absolute replay, env_args styles, round trips, errors."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pytest

from kdpe_gym.geometry.rotations import matrix_to_rotation_6d
from kdpe_gym.manipulation.datasets.lerobot_io import (
    DatasetError,
    is_complete,
    load_episodes,
    open_dataset,
)
from kdpe_gym.manipulation.datasets.robomimic_hdf5 import (
    absolute_7d_to_10d,
    absolute_10d_to_7d,
    controller_spec,
    convert_robomimic,
    export_robomimic,
)

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

OLD_OSC_POSE = {
    "type": "OSC_POSE",
    "input_max": 1,
    "input_min": -1,
    "output_max": [0.05, 0.05, 0.05, 0.5, 0.5, 0.5],
    "output_min": [-0.05, -0.05, -0.05, -0.5, -0.5, -0.5],
    "kp": 150,
    "damping_ratio": 1,
    "impedance_mode": "fixed",
    "kp_limits": [0, 300],
    "damping_ratio_limits": [0, 10],
    "position_limits": None,
    "orientation_limits": None,
    "uncouple_pos_ori": True,
    "control_delta": True,
    "interpolation": None,
    "ramp_ratio": 0.2,
}


def _record_delta_demos(count: int, steps: int) -> tuple[list[dict], dict]:
    """Delta-action rollouts of Lift with the controller's own world-frame goals recorded."""
    from robosuite.controllers import load_composite_controller_config

    from kdpe_gym.manipulation.envs.robosuite_env import RobosuiteTaskEnv

    env = RobosuiteTaskEnv("Lift", action_mode="delta", terminate_on_success=False)
    demos = []
    for seed in range(count):
        rng = np.random.default_rng(seed)
        obs, _ = env.reset(seed=seed)
        rec: dict[str, list] = {k: [] for k in ("obs", "states", "actions", "goals")}
        for t in range(steps):
            action = np.concatenate(
                [
                    0.6 * np.sin(0.2 * t + rng.uniform(0, 6, 3)),
                    0.3 * rng.normal(size=3),
                    [1.0 if t > steps // 2 else -1.0],
                ]
            )
            rec["obs"].append(obs)
            rec["states"].append(env.sim.get_state().flatten())
            obs, *_ = env.step(action.astype(np.float32))
            arm = env.robosuite_env.robots[0].part_controllers["right"]
            pos = arm.origin_pos + arm.origin_ori @ arm.goal_pos
            rot = arm.origin_ori @ arm.goal_ori
            rec["goals"].append(np.concatenate([pos, matrix_to_rotation_6d(rot), action[6:]]))
            rec["actions"].append(action)
        demos.append({k: np.stack(v) if k != "obs" else v for k, v in rec.items()})
    env.close()
    controller = load_composite_controller_config(controller="BASIC", robot="Panda")
    env_args = {
        "env_name": "Lift",
        "env_version": "1.5.1",
        "type": 1,
        "env_kwargs": {
            "robots": ["Panda"],
            "controller_configs": controller,
            "control_freq": 20,
            "use_object_obs": True,
            "reward_shaping": False,
            "camera_names": ["agentview"],
        },
    }
    return demos, env_args


def _write_file(path: Path, demos: list[dict], env_args: dict, *, with_abs: bool = False) -> None:
    """A robomimic-layout file, written by hand with h5py (not with the exporter)."""
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        total = 0
        for i, demo in enumerate(demos):
            g = data.create_group(f"demo_{i}")
            obs = g.create_group("obs")
            for key in ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object"):
                obs.create_dataset(key, data=np.stack([o[key] for o in demo["obs"]]))
            g.create_dataset("actions", data=demo["actions"])
            if with_abs:
                g.create_dataset("actions_abs", data=absolute_10d_to_7d(demo["goals"]))
            g.create_dataset("states", data=demo["states"])
            t = len(demo["actions"])
            g.create_dataset("rewards", data=np.zeros(t))
            g.create_dataset("dones", data=(np.arange(t) == t - 1).astype(np.int64))
            g.attrs["num_samples"] = t
            total += t
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(env_args)
        mask = f.create_group("mask")
        mask.create_dataset("train", data=np.array([b"demo_0", b"demo_1"]))
        mask.create_dataset("valid", data=np.array([b"demo_2"]))
        mask.create_dataset("worse", data=np.array([b"demo_1", b"demo_2"]))
        mask.create_dataset("better", data=np.array([b"demo_0"]))


@pytest.fixture(scope="module")
def recorded() -> tuple[list[dict], dict]:
    return _record_delta_demos(count=3, steps=25)


@pytest.fixture(scope="module")
def v15_file(tmp_path_factory: pytest.TempPathFactory, recorded: tuple) -> Path:
    demos, env_args = recorded
    path = tmp_path_factory.mktemp("rm") / "lift_mh.hdf5"
    _write_file(path, demos, env_args)
    return path


def test_controller_specs_of_both_styles(recorded: tuple) -> None:
    _, env_args = recorded
    new = controller_spec(env_args)
    assert new.delta and new.ref_frame == "base"
    old_args = copy.deepcopy(env_args)
    old_args["env_kwargs"]["controller_configs"] = OLD_OSC_POSE
    old = controller_spec(old_args)
    assert old.delta and old.composite["body_parts"]["right"]["type"] == "OSC_POSE"
    absolute = copy.deepcopy(old_args)
    absolute["env_kwargs"]["controller_configs"]["control_delta"] = False
    assert not controller_spec(absolute).delta


def test_delta_actions_become_the_controller_goals(
    v15_file: Path, recorded: tuple, tmp_path: Path
) -> None:
    demos, _ = recorded
    out = convert_robomimic(v15_file, tmp_path / "ds", progress=False)
    episodes = load_episodes(out)
    assert len(episodes) == 3
    for ep, demo in zip(episodes, demos, strict=True):
        np.testing.assert_allclose(ep.action, demo["goals"], atol=1e-5)
        np.testing.assert_array_equal(ep.delta_action, demo["actions"])
        np.testing.assert_array_equal(ep.sim_state, demo["states"])
    assert [e.info.skill_tier for e in episodes] == ["better", "worse", "worse"]
    assert open_dataset(out, filters="worse").episodes == [1, 2]
    assert open_dataset(out, filters=["worse", "train"]).episodes == [1]
    assert load_episodes(out)[0].info.profile == "mh"


def test_old_osc_pose_env_args_give_the_same_actions(recorded: tuple, tmp_path: Path) -> None:
    demos, env_args = recorded
    old_args = copy.deepcopy(env_args)
    old_args["env_kwargs"]["controller_configs"] = OLD_OSC_POSE
    path = tmp_path / "old.hdf5"
    _write_file(path, demos[:1], old_args)
    (ep,) = load_episodes(convert_robomimic(path, tmp_path / "ds", progress=False))
    np.testing.assert_allclose(ep.action, demos[0]["goals"], atol=1e-5)


def test_actions_abs_is_used_when_present(recorded: tuple, tmp_path: Path) -> None:
    demos, env_args = recorded
    path = tmp_path / "abs.hdf5"
    broken = copy.deepcopy(env_args)
    broken["env_name"] = "NoSuchTask"  # a replay would fail: actions_abs must be read instead
    _write_file(path, demos[:1], broken, with_abs=True)
    (ep,) = load_episodes(convert_robomimic(path, tmp_path / "ds", progress=False))
    expected = absolute_7d_to_10d(absolute_10d_to_7d(demos[0]["goals"]))
    np.testing.assert_allclose(ep.action, expected, atol=1e-6)


def test_round_trip_robomimic_lerobot_robomimic(v15_file: Path, tmp_path: Path) -> None:
    out = convert_robomimic(v15_file, tmp_path / "ds", progress=False)
    back = export_robomimic(out, tmp_path / "back.hdf5")
    with h5py.File(v15_file) as a, h5py.File(back) as b:
        assert json.loads(a["data"].attrs["env_args"]) == json.loads(b["data"].attrs["env_args"])
        assert sorted(a["data"]) == sorted(b["data"])
        for name in a["data"]:
            da, db = a["data"][name], b["data"][name]
            for key in ("actions", "states", "rewards", "dones"):
                np.testing.assert_array_equal(da[key][()], db[key][()], err_msg=key)
            for key in da["obs"]:
                np.testing.assert_array_equal(da["obs"][key][()], db["obs"][key][()])
            assert db["actions_abs"].shape == (da["actions"].shape[0], 7)
        assert sorted(a["mask"]) == sorted(b["mask"])
        for key in a["mask"]:
            assert sorted(a["mask"][key][()]) == sorted(b["mask"][key][()])


def test_missing_keys_and_bad_dimensions_name_the_problem(v15_file: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken.hdf5"
    with h5py.File(v15_file) as src, h5py.File(broken, "w") as dst:
        src.copy("data", dst)
        del dst["data/demo_1/obs/object"]
    with pytest.raises(DatasetError, match=r"demo_1 lacks \['obs/object'\]"):
        convert_robomimic(broken, tmp_path / "a", progress=False)
    assert not (tmp_path / "a").exists() or not any((tmp_path / "a").iterdir())

    wrong = tmp_path / "wrong.hdf5"
    with h5py.File(v15_file) as src, h5py.File(wrong, "w") as dst:
        src.copy("data", dst)
        del dst["data/demo_0/actions"]
        dst["data/demo_0"].create_dataset("actions", data=np.zeros((25, 12)))
    with pytest.raises(DatasetError, match=r"actions has shape \(25, 12\).*7-D"):
        convert_robomimic(wrong, tmp_path / "b", progress=False)
    assert not is_complete(tmp_path / "b")

    with pytest.raises(DatasetError, match=r"unknown filter\(s\) \['expert'\]"):
        convert_robomimic(v15_file, tmp_path / "c", filters=["expert"], progress=False)

    empty = tmp_path / "empty.hdf5"
    with h5py.File(empty, "w") as f:
        f.create_group("stuff")
    with pytest.raises(DatasetError, match="no 'data' group"):
        convert_robomimic(empty, tmp_path / "d", progress=False)


def test_refuses_existing_output(v15_file: Path, tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="--overwrite"):
        convert_robomimic(v15_file, tmp_path / "taken", progress=False)
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"


def test_cli_convert_and_export(
    v15_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kdpe_gym.cli import main

    out = tmp_path / "ds"
    assert main(["convert", "robomimic", str(v15_file), "--out", str(out), "--quiet"]) == 0
    assert is_complete(out)
    assert main(["export", "robomimic", str(out), "--out", str(tmp_path / "x.hdf5")]) == 0
    assert h5py.is_hdf5(tmp_path / "x.hdf5")
    missing = tmp_path / "nope.hdf5"
    assert main(["convert", "robomimic", str(missing), "--out", str(tmp_path / "n")]) == 2
    assert "nope.hdf5 does not exist" in capsys.readouterr().err
