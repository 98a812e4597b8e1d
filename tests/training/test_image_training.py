"""Image observations: a checkpoint trains from camera videos without pretrained weights and
samples populations from image observations."""

from __future__ import annotations

import json

import pytest
import torch

from kdpe_gym.training.presets import get_preset
from kdpe_gym.training.trainer import train
from kdpe_gym.wrappers.sampler import DiffusionPopulationSampler, decision_generator

from .synthetic_data import make_dataset

CAMERAS = ("agentview", "robot0_eye_in_hand")
TINY = get_preset("cpu-small").with_overrides(
    steps=2, batch_size=4, down_dims=(16, 32), save_freq=2, warmup_steps=1
)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    root = tmp_path_factory.mktemp("image_train")
    dataset = make_dataset(root / "dataset", episodes=2, length=20, cameras=CAMERAS)
    return train(dataset, root / "ckpt", TINY, progress=False)


def test_image_checkpoint_uses_both_cameras_and_no_pretrained_weights(checkpoint):
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["pretrained_backbone_weights"] is None
    images = {k: v["shape"] for k, v in config["input_features"].items() if "images" in k}
    assert images == {f"observation.images.{c}": [3, 32, 32] for c in CAMERAS}
    # LeRobot's crop is set from the camera size (90 %), not left at its 84-pixel default.
    assert config["crop_shape"] == [28, 28]


def test_image_checkpoint_samples_reproducible_populations(checkpoint):
    sampler = DiffusionPopulationSampler.from_pretrained(checkpoint, "DDIM", 4)
    g = torch.Generator().manual_seed(0)
    observation = {
        "observation.state": torch.rand(1, 2, 9, generator=g),
        "observation.environment_state": torch.rand(1, 2, 10, generator=g),
        **{f"observation.images.{c}": torch.rand(1, 2, 3, 32, 32, generator=g) for c in CAMERAS},
    }
    a = sampler.sample(observation, 3, decision_generator(5, 0)).actions
    b = sampler.sample(observation, 3, decision_generator(5, 0)).actions
    assert a.shape == (1, 3, 16, 10) and torch.isfinite(a).all()
    assert torch.equal(a, b)
