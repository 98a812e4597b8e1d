"""Training: the query mix and labels, loss going down, resume = uninterrupted, bad input."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.checkpoints import (
    WEIGHTS_FILE,
    load_model,
    new_model,
    read_config,
)
from kdpe_gym.grasping.completion.completers import completer_from_checkpoint
from kdpe_gym.grasping.completion.data import DataPlan, generate_dataset
from kdpe_gym.grasping.completion.presets import CompletionPreset, get_preset
from kdpe_gym.grasping.completion.training import (
    HEAD_PREFIXES,
    SAMPLING_THRESHOLDS,
    label_voxels,
    make_optimizer,
    near_surface_labels,
    sample_queries,
    set_rates,
    snapshots,
    train_completion,
)
from tests.grasping.completion.conftest import TINY_SOURCE, tiny_preset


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


def test_labels_use_the_reference_voxel_of_the_unit_cube_at_every_object_size() -> None:
    # The reference code labels on a 200³ grid of the normalised cube (tolerance 0.005); a
    # 5 mm world voxel divided by the object's scale was 1.0–4.1 metric cells on the env's
    # objects, a band whose perfect model scores 0.39 Jaccard (measured; 0.91 at 0.005).
    scales = np.array([0.05, 0.116, 0.19])
    for name in ("cpu-small", "paper"):
        voxels = label_voxels(get_preset("hyper", name), scales)
        assert torch.allclose(voxels, torch.full((3,), 0.005, dtype=torch.float64))
        assert float(voxels.max()) * 40 < 1.0  # thinner than one cell of the Jaccard's grid
    surface = torch.tensor([[[0.001, 0.001, 0.001]]])  # one surface point
    # on it, and 0.8 metric cells above it
    queries = torch.tensor([[[0.002, 0.002, 0.002], [0.002, 0.002, 0.02]]])
    thin = near_surface_labels(
        queries, surface, label_voxels(get_preset("hyper", "cpu-small"), scales[:1])
    )
    assert thin.tolist() == [[1.0, 0.0]]
    old = replace(get_preset("hyper", "cpu-small"), label_units="metres")
    assert torch.allclose(label_voxels(old, scales), torch.from_numpy(0.005 / scales))
    assert near_surface_labels(queries, surface, label_voxels(old, scales[:1])).tolist() == [
        [1.0, 1.0]
    ]


def test_checkpoints_older_than_label_units_load_as_metres() -> None:
    preset = get_preset("hyper", "cpu-small")
    saved = preset.to_json()
    assert CompletionPreset.from_json(saved) == preset
    del saved["label_units"]
    assert CompletionPreset.from_json(saved).label_units == "metres"
    with pytest.raises(InputError, match="label units"):
        replace(preset, label_units="inches")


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
    # the cut-off calibrated on training shapes: the same for both runs, used by the completer
    key = "sampling_threshold" if method == "hyper" else "voxel_threshold"
    calibrations = [read_config(tmp_path / name)["calibration"] for name in ("full", "part")]
    assert calibrations[0] == calibrations[1] and key in calibrations[0]
    if method == "hyper":
        assert calibrations[0][key] in SAMPLING_THRESHOLDS
        completer = completer_from_checkpoint(tmp_path / "full")
        assert completer.sampling.threshold == calibrations[0][key]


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


def test_encoder_rate_and_warm_up_train_resumably(tiny_dataset: Path, tmp_path: Path) -> None:
    """The encoder at its own rate, the heads at ``lr``, every rate ramped over the warm-up:
    a function of the step alone, so a resumed run equals an uninterrupted one."""
    preset = tiny_preset("hyper", 4).with_overrides(encoder_lr=1e-3, lr=1e-4, warmup_steps=3)
    model = new_model(preset)
    optimizer = make_optimizer(model, preset)
    encoder, heads = optimizer.param_groups
    assert encoder["base_lr"] == 1e-3 and heads["base_lr"] == 1e-4
    named = dict(model.named_parameters())
    assert {id(p) for p in heads["params"]} == {
        id(p) for n, p in named.items() if n.startswith(HEAD_PREFIXES)
    }
    assert len(encoder["params"]) + len(heads["params"]) == len(named)
    rates = []
    for step in range(5):
        set_rates(optimizer, preset, step)
        rates.append((encoder["lr"], heads["lr"]))
    assert rates[0] == pytest.approx((1e-3 / 3, 1e-4 / 3)) and rates[2] == rates[4] == (1e-3, 1e-4)
    full = train_completion(tiny_dataset, tmp_path / "full", preset, progress=False)
    train_completion(
        tiny_dataset, tmp_path / "part", preset.with_overrides(steps=2), progress=False
    )
    train_completion(tiny_dataset, tmp_path / "part", preset, resume=True, progress=False)
    a, b = (load_file(str(tmp_path / n / WEIGHTS_FILE)) for n in ("full", "part"))
    assert full.step == 4 and all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(InputError, match="hyper method only"):
        tiny_preset("usn").with_overrides(encoder_lr=1e-3)


def test_unchanged_presets_keep_one_rate_for_every_parameter() -> None:
    preset = tiny_preset("usn")
    optimizer = make_optimizer(new_model(preset), preset)
    set_rates(optimizer, preset, 0)
    assert len(optimizer.param_groups) == 1 and optimizer.param_groups[0]["lr"] == preset.lr


def test_cpu_budget_snapshots_and_calibration_shapes(
    tiny_dataset: Path, tmp_path: Path, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """An equal-compute run: CPU seconds accumulate in the log and the checkpoint, snapshots
    are loadable calibrated copies whose weights equal an uninterrupted run's at that step,
    the budget stops the run, and the thresholds can be chosen on another dataset."""
    other = generate_dataset(
        TINY_SOURCE,
        DataPlan({"train": 4}, seed=97, shard_size=5),
        tmp_path_factory.mktemp("calibration") / "data",
        progress=False,
    )
    preset = tiny_preset("usn", 6)
    run = train_completion(
        tiny_dataset, tmp_path / "run", preset, progress=False, snapshot_every=2,
        calibration_data=other,
    )  # fmt: skip
    found = snapshots(tmp_path / "run")
    assert [step for step, _, _ in found] == [2, 4, 6]
    seconds = [cpu for _, cpu, _ in found]
    assert 0 < seconds[0] < seconds[1] < seconds[2] == pytest.approx(run.cpu_seconds)
    history = json.loads((tmp_path / "run" / "training_log.json").read_text())
    assert [h["cpu_seconds"] for h in history][:3] == seconds
    short = train_completion(tiny_dataset, tmp_path / "short", preset.with_overrides(steps=4),
                             progress=False)  # fmt: skip
    snap = load_file(str(found[1][2] / WEIGHTS_FILE))
    full = load_file(str(tmp_path / "short" / WEIGHTS_FILE))
    assert short.step == 4 and all(torch.equal(snap[k], full[k]) for k in snap)
    assert "voxel_threshold" in read_config(found[1][2])["calibration"]
    assert load_model(found[1][2])[2] == 4
    # a budget smaller than one step stops after that step, and a resume keeps to it
    budget = train_completion(tiny_dataset, tmp_path / "b", preset, progress=False, cpu_budget=1e-9)
    assert budget.step == 1 and read_config(tmp_path / "b")["step"] == 1
    again = train_completion(
        tiny_dataset, tmp_path / "b", preset, resume=True, progress=False, cpu_budget=1e-9
    )
    assert again.step == 1
    with pytest.raises(InputError, match="CPU budget"):
        train_completion(tiny_dataset, tmp_path / "c", preset, progress=False, cpu_budget=0)


def test_resampled_near_surface_queries_stay_inside_without_piling_onto_the_faces() -> None:
    # A surface on the cube's top face, as the normalised frame puts an object's end face.
    surface = torch.rand(1, 4000, 3) - 0.5
    surface[..., 2] = 0.5
    clamped = sample_queries(surface, 4000, tiny_preset("hyper"), torch.Generator().manual_seed(0))
    resample = replace(tiny_preset("hyper"), off_cube="resample")
    redrawn = sample_queries(surface, 4000, resample, torch.Generator().manual_seed(0))
    noisy = slice(2000, 3600)  # surface 0.5, noisy 0.4, uniform 0.1 of the queries
    assert redrawn.abs().max() <= 0.5
    on_face = lambda q: float((q[0, noisy, 2] == 0.5).float().mean())  # noqa: E731
    assert on_face(clamped) > 0.4  # half the offsets point outward and are clamped onto the face
    assert on_face(redrawn) == 0.0
    torch.testing.assert_close(redrawn[0, :2000], clamped[0, :2000])  # on-surface ones unchanged
    again = sample_queries(surface, 4000, resample, torch.Generator().manual_seed(0))
    assert torch.equal(again, redrawn)


def test_unknown_off_cube_rule_is_refused() -> None:
    with pytest.raises(InputError, match="off-cube rule 'reflect'"):
        replace(tiny_preset("hyper"), off_cube="reflect")


def test_capacity_options_name_their_problem(
    tiny_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from kdpe_gym.cli import main

    base = ["train-completion", "--data", str(tiny_dataset), "--out", str(tmp_path / "m")]
    with pytest.raises(SystemExit) as exit_info:
        main([*base, "--method", "hyper", "--implicit-dims", "64,x"])
    assert exit_info.value.code == 2
    assert "expected comma-separated integers, got '64,x'" in capsys.readouterr().err
    assert main([*base, "--method", "usn", "--encoder-width", "2", "--quiet"]) == 2
    assert "apply to --method hyper only" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()
