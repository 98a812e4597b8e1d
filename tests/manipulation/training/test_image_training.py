"""Image observations: a checkpoint trains from camera videos without pretrained weights and
samples populations from image observations."""

from __future__ import annotations

import json

import pytest
import torch

from kdpe_gym.manipulation.training.presets import get_preset
from kdpe_gym.manipulation.training.trainer import build_config, dataset_meta, train
from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler, decision_generator

from .synthetic_data import make_dataset

CAMERAS = ("agentview", "robot0_eye_in_hand")
TINY = get_preset("cpu-small").with_overrides(
    steps=2, batch_size=4, down_dims=(16, 32), save_freq=2, warmup_steps=1
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("image_data")
    return make_dataset(root / "dataset", episodes=2, length=20, cameras=CAMERAS)


@pytest.fixture(scope="module")
def checkpoint(dataset, tmp_path_factory):
    return train(dataset, tmp_path_factory.mktemp("image_ckpt") / "ckpt", TINY, progress=False)


def test_image_checkpoint_uses_both_cameras_and_no_pretrained_weights(checkpoint):
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["pretrained_backbone_weights"] is None
    images = {k: v["shape"] for k, v in config["input_features"].items() if "images" in k}
    assert images == {f"observation.images.{c}": [3, 32, 32] for c in CAMERAS}
    # An image policy sees the robot and the cameras, not the privileged object state.
    assert set(config["input_features"]) == {"observation.state", *map(_image_key, CAMERAS)}
    # LeRobot's crop is set from the camera size (90 %), not left at its 84-pixel default.
    assert config["crop_shape"] == [28, 28]


def test_image_checkpoint_samples_reproducible_populations(checkpoint):
    sampler = DiffusionPopulationSampler.from_pretrained(checkpoint, "DDIM", 4)
    g = torch.Generator().manual_seed(0)
    observation = {
        "observation.state": torch.rand(1, 2, 9, generator=g),
        **{f"observation.images.{c}": torch.rand(1, 2, 3, 32, 32, generator=g) for c in CAMERAS},
    }
    a = sampler.sample(observation, 3, decision_generator(5, 0)).actions
    b = sampler.sample(observation, 3, decision_generator(5, 0)).actions
    assert a.shape == (1, 3, 16, 10) and torch.isfinite(a).all()
    assert torch.equal(a, b)


def _image_key(camera: str) -> str:
    return f"observation.images.{camera}"


@pytest.mark.parametrize(
    ("observations", "expected"),
    [
        ("auto", {"observation.state", *map(_image_key, CAMERAS)}),
        ("low_dim", {"observation.state", "observation.environment_state"}),
        ("all", {"observation.state", "observation.environment_state", *map(_image_key, CAMERAS)}),
    ],
)
def test_observations_choose_the_policy_inputs(dataset, observations, expected):
    config = build_config(dataset_meta(dataset), TINY, "cpu", observations=observations)
    assert set(config.input_features) == expected


def test_image_observations_need_cameras(tmp_path):
    low_dim = make_dataset(tmp_path / "low_dim", episodes=2, length=20)
    with pytest.raises(ValueError, match=r"needs camera features.*--images"):
        build_config(dataset_meta(low_dim), TINY, "cpu", observations="image")
    with pytest.raises(ValueError, match="unknown observations 'pixels'"):
        build_config(dataset_meta(low_dim), TINY, "cpu", observations="pixels")


def test_in_memory_camera_windows_equal_lerobot_video_samples(dataset):
    """Frames decoded once and windowed by index are LeRobot's per-sample decodes, bit for bit,
    pads included, at episode starts, middles and ends."""
    from kdpe_gym.manipulation.datasets.lerobot_io import action_chunk_timestamps, open_dataset
    from kdpe_gym.manipulation.training.chunks import InMemoryChunks, image_bytes

    cameras = [_image_key(c) for c in CAMERAS]
    stamps = action_chunk_timestamps(16, 2, 20, image_keys=cameras)
    reference = open_dataset(dataset, delta_timestamps=stamps)
    plain = open_dataset(dataset)
    chunks = InMemoryChunks(plain, ["observation.state"], 2, 16, image_keys=cameras)
    assert image_bytes(plain, cameras) == 2 * 40 * 3 * 32 * 32
    rows = [0, 1, 19, 20, 21, 39]
    ours = chunks.batch(torch.tensor(rows))
    for i, row in enumerate(rows):
        item = reference[row]
        for key in cameras:
            assert ours[key].dtype == item[key].dtype == torch.float32
            assert torch.equal(ours[key][i], item[key])
            assert torch.equal(ours[f"{key}_is_pad"][i], item[f"{key}_is_pad"])


def test_camera_training_without_memory_goes_through_lerobots_loader(
    dataset, tmp_path, monkeypatch
):
    """Above the memory limit the same run trains through LeRobot's DataLoader."""
    import kdpe_gym.manipulation.training.trainer as trainer

    monkeypatch.setattr(trainer, "MAX_IMAGE_BYTES", 0)
    built = []
    real = torch.utils.data.DataLoader
    monkeypatch.setattr(
        torch.utils.data, "DataLoader", lambda *a, **k: built.append(k) or real(*a, **k)
    )
    out = train(dataset, tmp_path / "ckpt", TINY, progress=False)
    assert (out / "model.safetensors").is_file() and len(built) == 1


def test_unknown_data_path_is_refused(dataset, tmp_path):
    with pytest.raises(ValueError, match=r"unknown data path 'disk'.*'memory'"):
        train(dataset, tmp_path / "ckpt", TINY, data_path="disk", progress=False)
