"""The LeRobot plug-in: ``--env.type=kdpe_gym`` and ``--policy.type=kdpe`` inside lerobot-eval."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from kdpe_gym.manipulation.wrappers.lerobot_plugin import KDPEGymEnvConfig, KDPESelectionConfig
from kdpe_gym.manipulation.wrappers.lerobot_plugin.env_adapter import LeRobotObservationWrapper
from tests.manipulation.wrappers.toy_env import TOY_HORIZON, ToyReachEnv

REPO = Path(__file__).resolve().parents[3]
TOY = "tests.manipulation.wrappers.toy_env:KDPEToyReach-v0"
PLUGIN = "kdpe_gym.manipulation.wrappers.lerobot_plugin"
OLD_PLUGIN = "kdpe_gym.wrappers.lerobot_plugin"  # the previous release's path, still accepted


def eval_args(checkpoint: Path, out: Path, selector: str, plugin: str = PLUGIN) -> list[str]:
    return [
        f"--env.discover_packages_path={plugin}",
        "--env.type=kdpe_gym",
        f"--env.env_id={TOY}",
        "--policy.type=kdpe",
        f"--policy.checkpoint={checkpoint}",
        f"--policy.selector={selector}",
        "--policy.population_size=6",
        "--policy.num_inference_steps=4",
        "--policy.device=cpu",
        "--eval.n_episodes=3",
        "--eval.batch_size=2",
        f"--output_dir={out}",
    ]


@pytest.mark.slow
@pytest.mark.parametrize("selector", ["dp", "kdpe", "tr-kdpe", "kdpe-ood"])
def test_lerobot_eval_runs_every_selector(tiny_checkpoint, tmp_path, monkeypatch, selector):
    from lerobot.scripts.lerobot_eval import eval_main

    out = tmp_path / "eval"
    monkeypatch.setattr(sys, "argv", ["lerobot-eval", *eval_args(tiny_checkpoint, out, selector)])
    eval_main()
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 3
    assert len(info["per_task"][0]["metrics"]["successes"]) == 3


@pytest.mark.slow
@pytest.mark.parametrize("plugin", [PLUGIN, OLD_PLUGIN])
def test_lerobot_eval_console_script_with_plugin(tiny_checkpoint, tmp_path, plugin):
    out = tmp_path / "eval"
    exe = Path(sys.executable).with_name("lerobot-eval")
    env = {**os.environ, "PYTHONPATH": str(REPO), "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(
        [str(exe), *eval_args(tiny_checkpoint, out, "kdpe", plugin)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads((out / "eval_info.json").read_text())["overall"]["n_episodes"] == 3


def test_plain_diffusion_checkpoint_runs_on_the_kdpe_gym_env(
    tiny_checkpoint, tmp_path, monkeypatch
):
    """LeRobot's own diffusion policy (``--policy.path``) also evaluates on our env type."""
    from lerobot.scripts.lerobot_eval import eval_main

    out = tmp_path / "eval"
    args = [
        "lerobot-eval",
        f"--env.discover_packages_path={PLUGIN}",
        "--env.type=kdpe_gym",
        f"--env.env_id={TOY}",
        f"--policy.path={tiny_checkpoint}",
        "--policy.num_inference_steps=4",
        "--policy.device=cpu",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        f"--output_dir={out}",
    ]
    monkeypatch.setattr(sys, "argv", args)
    eval_main()
    assert json.loads((out / "eval_info.json").read_text())["overall"]["n_episodes"] == 1


def test_env_config_declares_lerobot_features():
    cfg = KDPEGymEnvConfig(env_id=TOY, cameras=["agentview"], image_size=32)
    assert cfg.type == "kdpe_gym" and cfg.gym_id == TOY
    assert cfg.env_state_dim == 10 and cfg.episode_length == TOY_HORIZON
    assert cfg.features_map["agent_pos"] == "observation.state"
    assert cfg.features_map["pixels/agentview"] == "observation.images.agentview"
    assert cfg.features["action"].shape == (10,)
    assert KDPEGymEnvConfig(task="Can", env_state_dim=14).gym_id == "kdpe_gym/Can-v0"


def test_observation_wrapper_maps_robomimic_keys():
    env = LeRobotObservationWrapper(ToyReachEnv())
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"agent_pos", "environment_state"}
    assert obs["agent_pos"].shape == (9,) and obs["agent_pos"].dtype == np.float32
    assert env.observation_space["agent_pos"].shape == (9,)
    assert env.metadata["render_fps"] == 20
    assert env.render().dtype == np.uint8
    with pytest.raises(KeyError, match="agentview_image"):
        LeRobotObservationWrapper(ToyReachEnv(), cameras=["agentview"])


def test_kdpe_policy_config_validates_fields(tiny_checkpoint):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    assert PreTrainedConfig.get_choice_class("kdpe") is KDPESelectionConfig
    with pytest.raises(ValueError, match="selector"):
        KDPESelectionConfig(checkpoint=str(tiny_checkpoint), selector="best")
    with pytest.raises(ValueError, match=r"--policy\.checkpoint is required"):
        KDPESelectionConfig().validate_features()
    cfg = KDPESelectionConfig(
        checkpoint=str(tiny_checkpoint), selector="tr_kdpe", population_size=4, device="cpu"
    )
    assert cfg.selector == "tr-kdpe"
    policy = get_policy_class("kdpe")(cfg)
    pre, post = make_pre_post_processors(cfg)
    env = gym.make(TOY)
    obs, _ = env.reset(seed=0)
    batch = pre(
        {
            "observation.state": torch.from_numpy(
                np.concatenate(
                    [obs["robot0_eef_pos"], obs["robot0_eef_quat"], obs["robot0_gripper_qpos"]]
                )
            ),
            "observation.environment_state": torch.from_numpy(obs["object"]),
        }
    )
    policy.reset()
    action = post(policy.select_action(batch))
    assert action.shape == (1, 10)
    assert policy.predict_action_chunk(batch).shape == (1, 8, 10)
    assert policy.records[0].method == "tr-kdpe"
    with pytest.raises(ValueError, match="no training loss"):
        policy.forward(batch)


@pytest.mark.slow
def test_lerobot_eval_on_the_robosuite_lift_task(tiny_checkpoint, tmp_path, monkeypatch):
    """The README command on the real ``kdpe_gym/Lift-v0`` env (episodes cut to 16 steps)."""
    from lerobot.scripts.lerobot_eval import eval_main

    out = tmp_path / "eval"
    args = [
        "lerobot-eval",
        f"--env.discover_packages_path={PLUGIN}",
        "--env.type=kdpe_gym",
        "--env.task=Lift",
        "--env.episode_length=16",
        "--policy.type=kdpe",
        f"--policy.checkpoint={tiny_checkpoint}",
        "--policy.selector=kdpe",
        "--policy.population_size=4",
        "--policy.num_inference_steps=2",
        "--policy.device=cpu",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        f"--output_dir={out}",
    ]
    monkeypatch.setattr(sys, "argv", args)
    eval_main()
    assert json.loads((out / "eval_info.json").read_text())["overall"]["n_episodes"] == 1
