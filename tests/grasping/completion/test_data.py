"""The on-disk dataset: format, memory-mapped reading, resume, refusal, and the primitive source."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.grasping.completion.data import (
    MANIFEST,
    SHARD_DIR,
    CompletionDataset,
    generate_dataset,
)
from tests.grasping.completion.conftest import TINY_PLAN, TINY_POINTS, TINY_SOURCE


def test_dataset_holds_normalised_pairs_per_split(tiny_dataset: Path) -> None:
    data = CompletionDataset(tiny_dataset)
    assert len(data) == 20
    assert len(CompletionDataset(tiny_dataset, splits=("holdout_models",))) == 4
    item = data[0]
    assert item["partial"].shape == (TINY_POINTS, 3) and item["complete"].shape == (2048, 3)
    assert item["partial"].dtype == np.float32 and item["camera_pose"].shape == (4, 4)
    # The complete cloud fills the unit cube of its own normalised frame.
    extent = item["complete"].max(0) - item["complete"].min(0)
    assert np.all(item["complete"] >= -0.5 - 1e-5) and np.all(item["complete"] <= 0.5 + 1e-5)
    assert extent.max() == pytest.approx(1.0, abs=0.02)
    # The partial view lies on the surface and covers only part of it.
    to_surface = cKDTree(item["complete"]).query(item["partial"])[0]
    to_view = cKDTree(item["partial"]).query(item["complete"])[0]
    assert to_surface.mean() < 0.03 and to_view.mean() > 2 * to_surface.mean()
    world = data.frame(0).to_world(item["partial"])
    sample = TINY_SOURCE.sample("train", int(item["seed"]))
    np.testing.assert_allclose(world, sample.partial, atol=1e-6)
    assert {data[i]["split"] for i in range(len(data))} == {
        "train",
        "holdout_views",
        "holdout_models",
    }


def test_splits_follow_the_protocol(tiny_dataset: Path) -> None:
    data = CompletionDataset(tiny_dataset)
    for i in range(len(data)):
        item = data[i]
        holdout_model = TINY_SOURCE.is_holdout_model(int(item["model"]))
        assert holdout_model == (item["split"] == "holdout_models")
        if item["split"] != "holdout_models":
            assert (int(item["view"]) % 4 == 3) == (item["split"] == "holdout_views")


def test_resume_after_an_interruption_writes_the_same_bytes(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    out = generate_dataset(TINY_SOURCE, TINY_PLAN, tmp_path / "again", progress=False)
    manifest = json.loads((out / MANIFEST).read_text())
    reference = {name: entry["sha256"] for name, entry in manifest["shards"].items()}
    dropped = sorted(manifest["shards"])[-2]
    del manifest["shards"][dropped]
    manifest["complete"] = False
    (out / MANIFEST).write_text(json.dumps(manifest))
    (out / SHARD_DIR / dropped).unlink()
    with pytest.raises(InputError, match="unfinished"):
        CompletionDataset(out)
    generate_dataset(TINY_SOURCE, TINY_PLAN, out, resume=True, progress=False)
    resumed = json.loads((out / MANIFEST).read_text())
    assert {n: e["sha256"] for n, e in resumed["shards"].items()} == reference
    first = json.loads((tiny_dataset / MANIFEST).read_text())
    assert {n: e["sha256"] for n, e in first["shards"].items()} == reference


def test_existing_folders_and_mismatched_resumes_are_refused(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    with pytest.raises(InputError, match="--resume"):
        generate_dataset(TINY_SOURCE, TINY_PLAN, tiny_dataset, progress=False)
    out = generate_dataset(TINY_SOURCE, TINY_PLAN, tmp_path / "d", progress=False)
    other = type(TINY_PLAN)({"train": 3}, seed=TINY_PLAN.seed, shard_size=5)
    with pytest.raises(InputError, match="different plan"):
        generate_dataset(TINY_SOURCE, other, out, resume=True, progress=False)
    generate_dataset(TINY_SOURCE, other, out, overwrite=True, progress=False)
    assert len(CompletionDataset(out)) == 3
    with pytest.raises(MissingInputError):
        CompletionDataset(tmp_path / "nothing")
