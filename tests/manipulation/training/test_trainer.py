"""Training through LeRobot on a real-format dataset: checkpoint, resume, filters, CLI."""

from __future__ import annotations

import json

import pytest
import torch

from kdpe_gym.cli import main
from kdpe_gym.manipulation.training.presets import get_preset
from kdpe_gym.manipulation.training.trainer import STATE_FILE, train
from tests.manipulation.training.synthetic_data import make_dataset

TINY = get_preset("cpu-small").with_overrides(
    steps=4, batch_size=8, down_dims=(16, 32), save_freq=2, warmup_steps=1
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("train") / "dataset", episodes=4, length=30)


def test_training_writes_a_lerobot_checkpoint(dataset, tmp_path):
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    losses = []

    def record(_step: int, loss: float) -> None:
        losses.append(loss)

    out = train(dataset, tmp_path / "ckpt", TINY, progress=False, on_step=record)
    assert len(losses) == 4 and all(torch.isfinite(torch.tensor(losses)))
    for name in (
        "config.json",
        "model.safetensors",
        "policy_preprocessor.json",
        "policy_postprocessor.json",
        STATE_FILE,
    ):
        assert (out / name).is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["type"] == "diffusion_min_range"  # the same type as --engine lerobot
    assert (config["horizon"], config["n_obs_steps"], config["n_action_steps"]) == (16, 2, 8)
    assert config["pretrained_backbone_weights"] is None
    assert config["do_mask_loss_for_padding"] is True
    assert config["normalization_mapping"]["ENV"] == "MIN_MAX"
    policy = DiffusionPolicy.from_pretrained(str(out))
    assert policy.config.output_features["action"].shape == (10,)
    run = json.loads((out / "kdpe_training.json").read_text())
    assert run["step"] == 4 and run["episodes"] == 4


def test_saved_action_stats_keep_a_minimum_range(dataset, tmp_path):
    from safetensors.torch import load_file

    out = train(dataset, tmp_path / "ckpt", TINY.with_overrides(steps=1), progress=False)
    stats = load_file(out / "policy_postprocessor_step_0_unnormalizer_processor.safetensors")
    widths = stats["action.max"] - stats["action.min"]
    # rot6d is constant in the synthetic demos: without the fix its range would be 0.
    assert (widths >= TINY.min_range - 1e-6).all()


def test_resume_continues_from_the_last_checkpoint(dataset, tmp_path):
    out = tmp_path / "ckpt"
    train(dataset, out, TINY.with_overrides(steps=2), progress=False)
    with pytest.raises(FileExistsError, match="--resume"):
        train(dataset, out, TINY.with_overrides(steps=2), progress=False)
    with pytest.raises(ValueError, match=r"steps 2 -> 4.*a longer run is a new run"):
        train(dataset, out, TINY, progress=False, resume=True)
    # Simulate an interrupted 4-step run: rewind its saved state to the step-2 save, resume.
    steps = []
    out2 = tmp_path / "ckpt2"
    first = train(dataset, out2, TINY, progress=False, on_step=lambda s, _: steps.append(s))
    state = torch.load(first / STATE_FILE, weights_only=False)
    assert state["step"] == 4
    state["step"] = 2  # pretend the run stopped at its step-2 save
    torch.save(state, first / STATE_FILE)
    steps.clear()
    train(dataset, out2, TINY, progress=False, resume=True, on_step=lambda s, _: steps.append(s))
    assert steps == [3, 4]
    with pytest.raises(FileNotFoundError, match="drop --resume"):
        train(dataset, tmp_path / "empty", TINY, progress=False, resume=True)


def test_episode_filter_selects_mixed_quality_demos(dataset, tmp_path):
    out = train(
        dataset, tmp_path / "mh", TINY.with_overrides(steps=1), filters="mh", progress=False
    )
    assert json.loads((out / "kdpe_training.json").read_text())["episodes"] == 2
    with pytest.raises(ValueError, match="unknown episode filter"):
        train(dataset, tmp_path / "bad", TINY, filters="expert", progress=False)


def test_train_command_line(dataset, tmp_path, capsys):
    out = tmp_path / "cli"
    code = main(
        [
            "train",
            "--dataset",
            str(dataset),
            "--out",
            str(out),
            "--preset",
            "cpu-small",
            "--steps",
            "1",
            "--batch-size",
            "8",
            "--no-progress",
        ]
    )
    assert code == 0 and (out / "model.safetensors").is_file()
    assert "checkpoint written" in capsys.readouterr().out


def test_in_memory_windows_match_lerobot_delta_timestamps(dataset):
    from kdpe_gym.manipulation.datasets.lerobot_io import action_chunk_timestamps, open_dataset
    from kdpe_gym.manipulation.training.chunks import InMemoryChunks

    keys = ["observation.state", "observation.environment_state"]
    reference = open_dataset(dataset, delta_timestamps=action_chunk_timestamps(16, 2, 20))
    chunks = InMemoryChunks(open_dataset(dataset), keys, n_obs_steps=2, horizon=16)
    assert len(chunks) == len(reference)
    rows = [0, 1, 17, 29, 30, 59, len(reference) - 1]  # episode starts, middles and ends
    ours = chunks.batch(torch.tensor(rows))
    for i, row in enumerate(rows):
        item = reference[row]
        for key in [*keys, "action"]:
            torch.testing.assert_close(ours[key][i], item[key])
        assert torch.equal(ours["action_is_pad"][i], item["action_is_pad"])
        assert torch.equal(ours["observation.state_is_pad"][i], item["observation.state_is_pad"])
