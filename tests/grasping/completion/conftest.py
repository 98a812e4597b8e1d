"""Shared fixtures of the completion tests: a tiny primitive dataset and tiny presets."""

from __future__ import annotations

from pathlib import Path

import pytest

from kdpe_gym.grasping.completion.data import DataPlan, generate_dataset
from kdpe_gym.grasping.completion.models.hyper import HyperConfig
from kdpe_gym.grasping.completion.models.usn import USNConfig
from kdpe_gym.grasping.completion.models.varley import VarleyConfig
from kdpe_gym.grasping.completion.presets import CompletionPreset, SamplingConfig
from kdpe_gym.grasping.completion.sources import PrimitiveSource

TINY_POINTS = 256
TINY_SOURCE = PrimitiveSource(
    num_models=20, views_per_model=8, num_points=TINY_POINTS, complete_points=2048
)
TINY_PLAN = DataPlan({"train": 12, "holdout_views": 4, "holdout_models": 4}, seed=3, shard_size=5)


def tiny_preset(method: str, steps: int = 4) -> CompletionPreset:
    """A preset small enough to train a few steps in about a second."""
    models = {
        "hyper": HyperConfig(
            num_points=TINY_POINTS,
            grouper_k=4,
            proxy_counts=(64, 16),
            grouper_channels=(8, 8, 8, 16),
            embed_dim=16,
            depth=2,
            num_heads=2,
            graph_k=4,
            global_dims=(32, 32),
        ),
        "varley": VarleyConfig(filters=4, hidden=16),
        "usn": USNConfig(channels=(4, 4, 8), bottleneck=16, samples=3),
    }
    return CompletionPreset(
        name="tiny",
        method=method,
        model=models[method],
        steps=steps,
        batch_size=4,
        lr=1e-3,
        queries=512,
        save_every=2,
        sampling=SamplingConfig(start_points=512, iterations=5, output_points=256),
        seed=11,
    )


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 20-shape dataset of primitives (12 train, 4 + 4 holdout)."""
    out = tmp_path_factory.mktemp("completion") / "data"
    return generate_dataset(TINY_SOURCE, TINY_PLAN, out, progress=False)
