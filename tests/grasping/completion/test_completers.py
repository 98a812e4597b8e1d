"""Completers: world frame in and out, confidence in [0, 1], frame handling, evaluation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.checkpoints import new_model
from kdpe_gym.grasping.completion.clouds import resample_to
from kdpe_gym.grasping.completion.completers import HyperCompleter, VoxelCompleter, completer_for
from kdpe_gym.grasping.completion.data import CompletionDataset
from kdpe_gym.grasping.completion.evaluation import evaluate_on_dataset, summary_table
from kdpe_gym.grasping.completion.frame import NormalisedFrame, estimate_frame_from_partial
from kdpe_gym.grasping.completion.presets import SamplingConfig
from tests.grasping.completion.conftest import tiny_preset

SAMPLING = SamplingConfig(start_points=4000, iterations=20, output_points=256)


class SphereImplicit(torch.nn.Module):
    """A stand-in HyperCompletion whose implicit surface is a sphere of radius 0.3, whatever
    the input: it checks the completer's frame handling independently of training."""

    def __init__(self) -> None:
        super().__init__()
        self.config = tiny_preset("hyper").model

    def encode(self, partial: torch.Tensor) -> torch.Tensor:
        return torch.zeros(len(partial), 1)

    def implicit_weights(self, feature: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
        return [(feature,)]

    def logits(self, layers, queries: torch.Tensor) -> torch.Tensor:
        return 6.0 - 20000.0 * (queries.norm(dim=-1) - 0.3) ** 2


def test_hyper_completer_returns_world_points_in_the_given_frame() -> None:
    frame = NormalisedFrame(center=(0.1, -0.2, 0.8), scale=0.12)
    completer = HyperCompleter(SphereImplicit(), SAMPLING, frame_refinements=0)
    partial = frame.to_world(np.random.default_rng(0).uniform(-0.3, 0.3, (300, 3)))
    completion = completer.complete(partial, seed=1, frame=frame)
    assert completion.frame == frame and len(completion.points) == 256
    np.testing.assert_allclose(completion.points, frame.to_world(completion.normalised), atol=1e-6)
    radii = np.linalg.norm(completion.points - np.array(frame.center), axis=1)
    assert np.abs(radii - 0.3 * frame.scale).max() < 0.015 * frame.scale
    assert ((completion.confidence > 0.85) & (completion.confidence <= 1)).all()
    assert set(completion.timings) == {"encode", "sample", "total"}
    again = completer.complete(partial, seed=1, frame=frame)
    assert np.array_equal(again.points, completion.points)


def test_estimated_frame_is_refined_by_the_completion() -> None:
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(3000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    cap = directions[directions[:, 0] > 0.3] * 0.05 + np.array([0.0, 0.0, 1.0])
    first = HyperCompleter(SphereImplicit(), SAMPLING, frame_refinements=0).complete(cap, seed=0)
    assert first.frame == estimate_frame_from_partial(resample_to(cap.astype(np.float32), 256))
    refined = HyperCompleter(SphereImplicit(), SAMPLING, frame_refinements=1).complete(cap, seed=0)
    low, high = np.percentile(
        np.concatenate([first.points, resample_to(cap.astype(np.float32), 256)]),
        [0.5, 99.5],
        axis=0,
    )
    assert refined.frame.scale == pytest.approx(float((high - low).max()))
    np.testing.assert_allclose(refined.frame.center, (low + high) / 2, atol=1e-9)


def test_voxel_completers_give_cells_with_probabilities(tiny_dataset: Path) -> None:
    data = CompletionDataset(tiny_dataset)
    frame = data.frame(0)
    partial = frame.to_world(data[0]["partial"])
    for method in ("varley", "usn"):
        preset = tiny_preset(method)
        for output in ("centres", "surface"):
            completer = completer_for(
                new_model(preset), preset, {"voxel_output": output, "voxel_threshold": 0.45}
            )
            completion = completer.complete(partial, seed=3, frame=frame)
            assert completion.points.shape[1] == 3 and len(completion.confidence) == len(
                completion.points
            )
            assert ((completion.confidence >= 0) & (completion.confidence <= 1)).all()
            if method == "usn" and len(completion.points):
                assert completion.uncertainty is not None and (completion.uncertainty >= 0).all()
    usn = completer_for(new_model(tiny_preset("usn")), tiny_preset("usn"))
    assert isinstance(usn, VoxelCompleter) and usn.samples == 3
    mean_a, _ = usn.probabilities(data[0]["partial"], seed=0)
    mean_b, _ = usn.probabilities(data[0]["partial"], seed=0)
    assert np.array_equal(mean_a, mean_b)


def test_bad_partial_clouds_are_input_errors() -> None:
    completer = HyperCompleter(SphereImplicit(), SAMPLING)
    with pytest.raises(InputError, match="non-empty"):
        completer.complete(np.zeros((0, 3)))
    with pytest.raises(InputError, match="NaN"):
        completer.complete(np.full((10, 3), np.nan))


def test_dataset_evaluation_scores_partial_and_models(tiny_dataset: Path) -> None:
    partial = evaluate_on_dataset(None, tiny_dataset, limit=2, progress=False)
    assert len(partial) == 6 and all(0 < r["jaccard"] < 1 for r in partial)
    preset = tiny_preset("varley")
    model = completer_for(new_model(preset), preset, {"voxel_threshold": 0.45})
    scored = evaluate_on_dataset(model, tiny_dataset, splits=("train",), limit=2, progress=False)
    assert [r["split"] for r in scored] == ["train", "train"]
    table = summary_table(partial + scored)
    assert "| partial |" in table and "| varley |" in table


def test_eval_completion_samples_hyper_as_the_thesis_by_default(
    tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 16384 output points (a perfect 4096-point completion scores only 0.82 Jaccard) from
    # ~10⁵ kept points, whatever the checkpoint's preset samples at grasp time.
    import kdpe_gym.grasping.completion.completers as completers
    from kdpe_gym.cli import main

    seen = []
    preset = tiny_preset("varley")

    def fake_checkpoint(path, options=None):
        seen.append(dict(options))
        return completer_for(new_model(preset), preset, {"voxel_threshold": 0.45})

    monkeypatch.setattr(completers, "completer_from_checkpoint", fake_checkpoint)
    out = tmp_path / "eval.json"
    argv = ["eval-completion", "--data", str(tiny_dataset), "--models", "m=unused"]
    assert main([*argv, "--splits", "train", "--limit", "1", "--out", str(out), "--quiet"]) == 0
    assert seen == [{"sampler": "gradient", "start_points": 32768, "output_points": 16384}]
    assert out.is_file()
