"""The ``cpu-image`` preset at toy size: a compact-encoder image policy trains on camera
videos, is seeded-deterministic, reloads into the sampler and runs a benchmark episode."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import load_file

import tests.manipulation.wrappers.toy_env  # noqa: F401  (registers the toy env)
from kdpe_gym.benchmark import BenchConfig, CheckpointSpec, ResultStore, run_benchmark
from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.policies.image_encoders import CompactRgbEncoder
from kdpe_gym.manipulation.training.presets import get_preset
from kdpe_gym.manipulation.training.trainer import STATE_FILE, build_config, dataset_meta, train
from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler, decision_generator

from .synthetic_data import make_dataset

CAMERA = "agentview"
IMAGE_KEY = f"observation.images.{CAMERA}"
TOY = "tests.manipulation.wrappers.toy_env:KDPEToyReach-v0"
TINY_IMAGE = get_preset("cpu-image").with_overrides(
    steps=3,
    batch_size=4,
    down_dims=(16, 32),
    compact_channels=(16, 16),
    image_size=32,
    crop_size=28,
    save_freq=3,
    warmup_steps=1,
)
"""``cpu-image`` with a toy UNet and encoder, on the synthetic data's 32×32 camera."""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("cpu_image_data")
    return make_dataset(root / "dataset", episodes=2, length=20, cameras=(CAMERA,))


@pytest.fixture(scope="module")
def checkpoint(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("cpu_image_ckpt") / "ckpt"
    return train(dataset, out, TINY_IMAGE, observations="image", progress=False)


def test_checkpoint_saves_the_compact_encoder_and_sees_no_object_state(checkpoint):
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["type"] == "diffusion_min_range"
    assert (config["image_encoder"], config["compact_channels"]) == ("compact", [16, 16])
    assert config["crop_shape"] == [28, 28] and config["pretrained_backbone_weights"] is None
    assert set(config["input_features"]) == {"observation.state", IMAGE_KEY}
    run = json.loads((checkpoint / "kdpe_training.json").read_text())
    assert run["preset"]["name"] == "cpu-image" and run["step"] == 3


def test_two_seeded_trainings_give_identical_weights(dataset, checkpoint, tmp_path):
    again = train(dataset, tmp_path / "again", TINY_IMAGE, observations="image", progress=False)
    first, second = (
        load_file(checkpoint / "model.safetensors"),
        load_file(again / "model.safetensors"),
    )
    assert first.keys() == second.keys()
    for key, value in first.items():
        assert torch.equal(value, second[key]), key
    other = train(
        dataset,
        tmp_path / "other_seed",
        TINY_IMAGE.with_overrides(seed=1),
        observations="image",
        progress=False,
    )
    third = load_file(other / "model.safetensors")
    assert any(not torch.equal(value, third[key]) for key, value in first.items())


def test_sampler_rebuilds_the_compact_encoder_and_samples_reproducibly(checkpoint):
    sampler = DiffusionPopulationSampler.from_pretrained(checkpoint, "DDIM", 4)
    assert isinstance(sampler.policy.diffusion.rgb_encoder[0], CompactRgbEncoder)
    g = torch.Generator().manual_seed(0)
    observation = {
        "observation.state": torch.rand(1, 2, 9, generator=g),
        IMAGE_KEY: torch.rand(1, 2, 3, 32, 32, generator=g),
    }
    a = sampler.sample(observation, 5, decision_generator(7, 0)).actions
    b = sampler.sample(observation, 5, decision_generator(7, 0)).actions
    assert a.shape == (1, 5, 16, 10) and torch.isfinite(a).all() and torch.equal(a, b)


def test_benchmark_runs_an_image_episode_with_the_checkpoint(checkpoint, tmp_path):
    config = BenchConfig(
        tasks=(TOY,),
        checkpoints=(CheckpointSpec(task=TOY, quality="ph", path=str(checkpoint)),),
        methods=("dp", "kdpe"),
        episodes=1,
        repeats=1,
        population=4,
        videos=0,
        threads=1,
        env_kwargs={"obs_mode": "image", "cameras": (CAMERA,), "image_size": 32},
    )
    store = ResultStore.open(tmp_path / "bench", config)
    run_benchmark(config, store, progress=False)
    records = store.records()
    assert sorted(r["method"] for r in records) == ["dp", "kdpe"]
    for record in records:
        assert record["error"] is None and record["decisions"] >= 1
        assert all(0 <= c < 4 for c in record["choices"])


def test_the_preset_refuses_cameras_of_another_size(dataset):
    with pytest.raises(
        InputError, match=r"84x84 cameras, the dataset's are 32x32.*--image-size 84"
    ):
        build_config(dataset_meta(dataset), get_preset("cpu-image"), "cpu", observations="image")


def test_runs_saved_before_the_encoder_fields_resume(tmp_path):
    """A training state written before the preset had its image fields resumes unchanged."""
    data = make_dataset(tmp_path / "low_dim", episodes=2, length=20)
    preset = get_preset("cpu-small").with_overrides(
        steps=3, batch_size=4, down_dims=(16, 32), save_freq=3, warmup_steps=1
    )
    out = train(data, tmp_path / "ckpt", preset, progress=False)
    state = torch.load(out / STATE_FILE, weights_only=False)
    for name in ("image_encoder", "compact_channels", "image_size", "crop_size"):
        del state["preset"][name]
    state["step"] = 2  # as if the old run had stopped before its last step
    torch.save(state, out / STATE_FILE)
    steps: list[int] = []
    train(data, out, preset, resume=True, progress=False, on_step=lambda s, _: steps.append(s))
    assert steps == [3]
    with pytest.raises(InputError, match=r"other settings \(crop_size None -> 20\)"):
        train(data, out, preset.with_overrides(crop_size=20), resume=True, progress=False)
    with pytest.raises(InputError, match=r"steps 3 -> 6.*a longer run is a new run"):
        train(data, out, preset.with_overrides(steps=6), resume=True, progress=False)


@pytest.mark.slow
def test_an_image_policy_benchmark_is_identical_in_every_layout(checkpoint, tmp_path):
    """The image policy's records do not depend on processes, workers, a resume or a replay:
    each slot's agent encodes and denoises one observation at a time, so no episode's
    population is computed in a batch with another's (the camera encoder and the UNet's
    convolutions round differently at other batch sizes)."""
    from tests.benchmark.test_reproducibility import _assert_reproducible

    config = BenchConfig(
        tasks=(TOY,),
        checkpoints=(CheckpointSpec(task=TOY, quality="ph", path=str(checkpoint)),),
        methods=("dp", "kdpe"),
        episodes=3,
        repeats=1,
        population=4,
        videos=0,
        threads=1,
        env_kwargs={"obs_mode": "image", "cameras": (CAMERA,), "image_size": 32},
    )
    _assert_reproducible(config, tmp_path, [{"episode": 2, "method": "kdpe"}])
