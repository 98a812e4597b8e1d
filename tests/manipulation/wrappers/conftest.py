"""Fixtures for the policy wrappers: one tiny diffusion checkpoint trained for a few steps."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """A LeRobot diffusion checkpoint (UNet 16/32) trained 4 steps on synthetic Lift demos."""
    from kdpe_gym.manipulation.training.presets import get_preset
    from kdpe_gym.manipulation.training.trainer import train
    from tests.manipulation.training.synthetic_data import make_dataset

    root = tmp_path_factory.mktemp("wrappers")
    dataset = make_dataset(root / "dataset", episodes=4, length=30)
    preset = get_preset("cpu-small").with_overrides(
        steps=4, batch_size=8, down_dims=(16, 32), save_freq=4, warmup_steps=1
    )
    return train(dataset, root / "checkpoint", preset, progress=False)
