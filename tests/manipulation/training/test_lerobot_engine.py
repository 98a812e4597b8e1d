"""Training through LeRobot's own loop (``lerobot-train``): config, processors, run, resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from kdpe_gym.cli import main
from kdpe_gym.manipulation.policies.checkpoints import resolve_checkpoint
from kdpe_gym.manipulation.training.lerobot_engine import (
    lerobot_train_command,
    lerobot_train_config,
    train_with_lerobot,
)
from kdpe_gym.manipulation.training.presets import get_preset
from kdpe_gym.manipulation.training.trainer import dataset_meta
from tests.manipulation.training.synthetic_data import make_dataset

TINY = get_preset("cpu-small").with_overrides(
    steps=2, batch_size=8, down_dims=(16, 32), save_freq=2, warmup_steps=1
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("lerobot_engine") / "dataset", episodes=4)


def _normalizer_stats(pipeline) -> dict:
    step = next(s for s in pipeline.steps if hasattr(s, "stats") and s.stats)
    return step.stats


def test_train_config_carries_the_preset_and_the_filter(dataset, tmp_path) -> None:
    config = lerobot_train_config(dataset, tmp_path / "run", TINY, filters="mh")
    assert config.policy.type == "diffusion_min_range"
    assert config.policy.min_range == TINY.min_range
    assert config.policy.do_mask_loss_for_padding
    assert config.policy.pretrained_backbone_weights is None
    assert tuple(config.policy.down_dims) == (16, 32)
    assert (config.batch_size, config.steps, config.save_freq, config.seed) == (8, 2, 2, 0)
    assert config.dataset.episodes == [2, 3]  # make_dataset: the second half is mh
    assert not config.wandb.enable
    transformer = lerobot_train_config(dataset, tmp_path / "t", TINY, backbone="transformer")
    assert transformer.policy.type == "diffusion_transformer"
    assert transformer.dataset.episodes is None
    command = lerobot_train_command(tmp_path / "train_config.json", resume=True)
    assert "--policy.discover_packages_path=kdpe_gym.manipulation.policies" in command
    assert command[-1] == "--resume=true"
    with pytest.raises(ValueError, match="unknown episode filter"):
        lerobot_train_config(dataset, tmp_path / "run", TINY, filters="expert")


@pytest.mark.parametrize("backbone", ["cnn", "transformer"])
def test_policy_type_processors_widen_near_constant_ranges(dataset, backbone) -> None:
    from lerobot.policies.factory import make_pre_post_processors

    meta = dataset_meta(dataset)
    config = lerobot_train_config(dataset, "unused", TINY, backbone=backbone).policy
    preprocessor, _ = make_pre_post_processors(config, dataset_stats=meta.stats)
    stats = _normalizer_stats(preprocessor)
    for key in ("action", "observation.state", "observation.environment_state"):
        width = np.asarray(stats[key]["max"]) - np.asarray(stats[key]["min"])
        raw = np.asarray(meta.stats[key]["max"]) - np.asarray(meta.stats[key]["min"])
        assert np.all(width >= TINY.min_range - 1e-6), key
        wide = raw >= TINY.min_range
        np.testing.assert_allclose(width[wide], raw[wide], rtol=1e-6)
    assert np.any(
        np.asarray(meta.stats["action"]["max"]) - np.asarray(meta.stats["action"]["min"])
        < TINY.min_range
    ), "the synthetic data should have near-constant action dimensions"


@pytest.mark.slow
def test_lerobot_train_runs_resumes_and_loads(dataset, tmp_path) -> None:
    from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler

    run = tmp_path / "run"
    last = train_with_lerobot(dataset, run, TINY, filters="mh")
    assert last == run / "checkpoints" / "last" / "pretrained_model"
    assert (run / "checkpoints" / "000002" / "training_state").is_dir()
    assert json.loads((last / "config.json").read_text())["type"] == "diffusion_min_range"
    with pytest.raises(FileExistsError, match="--resume"):
        train_with_lerobot(dataset, run, TINY)

    assert (
        main(
            [
                "train",
                "--engine",
                "lerobot",
                "--dataset",
                str(dataset),
                "--out",
                str(run),
                "--steps",
                "4",
                "--batch-size",
                "8",
                "--resume",
            ]
        )
        == 0
    )
    assert (run / "checkpoints" / "000004" / "pretrained_model").is_dir()
    assert resolve_checkpoint(run) == run / "checkpoints" / "last" / "pretrained_model"
    saved = json.loads((last / "train_config.json").read_text())
    assert saved["steps"] == 4 and saved["dataset"]["episodes"] == [2, 3]

    sampler = DiffusionPopulationSampler.from_pretrained(run)
    stats = _normalizer_stats(sampler.preprocessor)
    width = np.asarray(stats["action"]["max"]) - np.asarray(stats["action"]["min"])
    assert np.all(width >= TINY.min_range - 1e-6)
    state = torch.zeros(1, sampler.n_obs_steps, 9)
    env_state = torch.zeros(1, sampler.n_obs_steps, 10)
    observation = {"observation.state": state, "observation.environment_state": env_state}
    first = sampler.sample(observation, 5, torch.Generator().manual_seed(3))
    again = sampler.sample(observation, 5, torch.Generator().manual_seed(3))
    assert first.actions.shape == (1, 5, sampler.horizon, 10)
    torch.testing.assert_close(first.actions, again.actions, rtol=0, atol=0)


def test_resume_without_a_run_says_so(dataset, tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train_with_lerobot(dataset, tmp_path / "none", TINY, resume=True)
    with pytest.raises(FileNotFoundError, match="LeRobot run directory"):
        resolve_checkpoint(tmp_path)
