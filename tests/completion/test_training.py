"""Training: the query mix and labels, loss going down, resume = uninterrupted, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from kdpe_gym.completion.checkpoints import WEIGHTS_FILE, load_model
from kdpe_gym.completion.training import near_surface_labels, sample_queries, train_completion
from kdpe_gym.errors import InputError
from tests.completion.conftest import tiny_preset


def test_query_mix_and_near_surface_labels() -> None:
    surface = torch.rand(1, 4000, 3) * torch.tensor([1.0, 1.0, 0.0]) - torch.tensor([0.5, 0.5, 0.0])
    preset = tiny_preset("hyper")
    queries = sample_queries(surface, 1000, preset, torch.Generator().manual_seed(0))
    assert queries.shape == (1, 1000, 3) and queries.abs().max() <= 0.5
    assert torch.all(queries[0, :500, 2] == 0)  # the first half lies on the surface (z = 0 here)
    labels = near_surface_labels(queries, surface, torch.tensor([0.02]))
    assert labels[0, :500].mean() > 0.95  # on-surface queries share a voxel with a surface point
    far = queries[0, :, 2].abs() > 0.04  # two voxels away from the plane: never labelled
    assert labels[0, far].sum() == 0


@pytest.mark.parametrize("method", ["hyper", "varley", "usn"])
def test_resume_matches_an_uninterrupted_run(
    method: str, tiny_dataset: Path, tmp_path: Path
) -> None:
    before = torch.random.get_rng_state()
    full = train_completion(tiny_dataset, tmp_path / "full", tiny_preset(method, 4), progress=False)
    train_completion(tiny_dataset, tmp_path / "part", tiny_preset(method, 2), progress=False)
    resumed = train_completion(
        tiny_dataset, tmp_path / "part", tiny_preset(method, 4), resume=True, progress=False
    )
    assert torch.equal(torch.random.get_rng_state(), before)
    assert full.step == resumed.step == 4
    a, b = (
        load_file(str(tmp_path / "full" / WEIGHTS_FILE)),
        load_file(str(tmp_path / "part" / WEIGHTS_FILE)),
    )
    assert all(torch.equal(a[k], b[k]) for k in a)
    model, preset, step = load_model(tmp_path / "full")
    assert step == 4 and preset == tiny_preset(method, 4) and not model.training


def test_loss_goes_down(tiny_dataset: Path, tmp_path: Path) -> None:
    preset = tiny_preset("varley", 30).with_overrides(save_every=10, lr=3e-3)
    result = train_completion(tiny_dataset, tmp_path / "v", preset, progress=False)
    history = json.loads((result.out / "training_log.json").read_text())
    assert [h["step"] for h in history] == [10, 20, 30]
    assert history[-1]["loss"] < 0.5 * history[0]["loss"]


def test_existing_checkpoint_and_changed_preset_are_refused(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    train_completion(tiny_dataset, tmp_path / "c", tiny_preset("usn", 2), progress=False)
    with pytest.raises(InputError, match="--resume"):
        train_completion(tiny_dataset, tmp_path / "c", tiny_preset("usn", 2), progress=False)
    with pytest.raises(InputError, match="same preset"):
        train_completion(
            tiny_dataset,
            tmp_path / "c",
            tiny_preset("usn", 4).with_overrides(lr=0.5),
            resume=True,
            progress=False,
        )
