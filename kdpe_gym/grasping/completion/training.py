"""Train a completion model (HyperCompletion, Varley or USN) on a completion dataset.

HyperCompletion (thesis ch. 6): per shape, ``preset.queries`` query points — 50 % on
the ground-truth surface, 40 % surface + N(0, 0.1²), 10 % uniform in the unit cube, clipped to
±0.5 — labelled 1 when the query's label voxel (``label_voxel`` = 0.005 of the unit cube, the
reference code's ``tolerance``; :func:`label_voxels`) holds ground-truth points: the reference
code's near-surface label, not inside/outside. Loss: BCE with logits. The voxel baselines
learn the complete cloud's 40³ occupancy from the partial cloud's, with BCE with logits per
cell (USN under its training dropout). All three: Adam, gradient clipping by value, ``train``
split only. After training, a voxel model's occupancy threshold and a HyperCompletion model's
sampler threshold τ are calibrated on training shapes (:func:`calibrate_voxel_threshold`,
:func:`calibrate_sampling_threshold`) and stored in the checkpoint; ``--resume`` on a finished
checkpoint calibrates it again without training.

Compute: the training loop's own CPU time (``time.process_time`` around each step, so
checkpointing and calibration are not counted) accumulates across resumes; every history entry
and checkpoint carries it as ``cpu_seconds``. ``cpu_budget`` stops a run once it has spent that
many CPU seconds, so methods can be compared at equal compute; ``snapshot_every`` keeps a
calibrated copy of the model every so many steps under ``snapshots/step-NNNNNNN/`` for learning
curves; ``calibration_data`` (another completion-data folder, e.g. generated with another seed)
chooses the thresholds on shapes the model never trained on.

Reproducibility: every random draw of step ``k`` (queries, dropout masks) comes from a
``torch.Generator`` seeded with (seed, k), and the data order of epoch ``e`` from one seeded with
(seed, e), so a run resumed from its last checkpoint continues exactly as an uninterrupted run
(same weights bit for bit). torch's global generator is never used.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.checkpoints import (
    CONFIG_FILE,
    STATE_FILE,
    load_model,
    new_model,
    read_config,
    save_checkpoint,
)
from kdpe_gym.grasping.completion.clouds import GRID_SIZE, occupancy_grid
from kdpe_gym.grasping.completion.data import CompletionDataset
from kdpe_gym.grasping.completion.presets import CompletionPreset

LOG_FILE = "training_log.json"
SNAPSHOT_DIR = "snapshots"
"""Sub-folder of a run's checkpoint folder holding its snapshots (``step-NNNNNNN``)."""


def derived_seed(*parts: int) -> int:
    """A 63-bit seed from integer parts (a pure function of them)."""
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(2, np.uint64)[0] >> 1)


def sample_queries(
    complete: torch.Tensor, count: int, preset: CompletionPreset, generator: torch.Generator
) -> torch.Tensor:
    """Training queries (B, count, 3) around ground-truth clouds (B, M, 3), normalised frame."""
    batch, points, _ = complete.shape
    on_surface = round(count * preset.surface_fraction)
    noisy = round(count * preset.noisy_fraction)
    uniform = count - on_surface - noisy
    picks = torch.randint(points, (batch, on_surface + noisy), generator=generator)
    anchors = torch.gather(complete, 1, picks.unsqueeze(-1).expand(-1, -1, 3))
    offsets = torch.randn(batch, noisy, 3, generator=generator) * preset.noise_std
    noisy_points = anchors[:, on_surface:] + offsets
    if preset.off_cube == "resample":
        noisy_points = _redraw_outside(noisy_points, anchors[:, on_surface:], preset, generator)
    anchors = torch.cat([anchors[:, :on_surface], noisy_points], dim=1)
    box = torch.rand(batch, uniform, 3, generator=generator) - 0.5
    return torch.cat([anchors, box], dim=1).clamp(-0.5, 0.5)


def _redraw_outside(
    points: torch.Tensor,
    anchors: torch.Tensor,
    preset: CompletionPreset,
    generator: torch.Generator,
    attempts: int = 32,
) -> torch.Tensor:
    """``points`` with every one outside the unit cube given a new offset from its anchor,
    drawn until it lands inside (after ``attempts`` rounds the few left are clamped)."""
    points = points.clone()
    for _ in range(attempts):
        outside = (points.abs() > 0.5).any(dim=-1)
        count = int(outside.sum())
        if count == 0:
            break
        offsets = torch.randn(count, 3, generator=generator) * preset.noise_std
        points[outside] = anchors[outside] + offsets
    return points


def near_surface_labels(
    queries: torch.Tensor, complete: torch.Tensor, voxel: torch.Tensor
) -> torch.Tensor:
    """1.0 where a query's voxel (side ``voxel[b]``, normalised units, grid anchored at -0.5)
    holds a ground-truth point of its shape, else 0.0: (B, Q)."""
    labels = torch.zeros(queries.shape[:2])
    for b in range(queries.shape[0]):
        cells_per_side = math.ceil(1.0 / float(voxel[b])) + 2

        def keys(
            points: torch.Tensor, side: int = cells_per_side, size: float = float(voxel[b])
        ) -> torch.Tensor:
            cells = torch.floor((points.double() + 0.5) / size).long().clamp(0, side - 1)
            return (cells[:, 0] * side + cells[:, 1]) * side + cells[:, 2]

        labels[b] = torch.isin(keys(queries[b]), keys(complete[b])).float()
    return labels


def label_voxels(preset: CompletionPreset, frame_scale: np.ndarray) -> torch.Tensor:
    """The label voxel's side per shape (B,), normalised units: ``preset.label_voxel`` itself
    (``label_units="normalised"``), or that many metres divided by each shape's ``frame_scale``
    (``"metres"``, how older checkpoints were trained)."""
    scale = np.asarray(frame_scale, dtype=np.float64)
    if preset.label_units == "metres":
        return torch.from_numpy(preset.label_voxel / scale)
    return torch.full(scale.shape, float(preset.label_voxel), dtype=torch.float64)


def occupancy_batch(clouds: np.ndarray) -> torch.Tensor:
    """(B, N, 3) normalised clouds → float occupancy (B, 1, 40, 40, 40)."""
    grids = np.stack([occupancy_grid(cloud, GRID_SIZE) for cloud in clouds])
    return torch.from_numpy(grids.astype(np.float32)).unsqueeze(1)


def training_loss(
    model: nn.Module,
    preset: CompletionPreset,
    batch: dict[str, np.ndarray],
    generator: torch.Generator,
    device: str = "cpu",
) -> torch.Tensor:
    """The loss of one batch (keys ``partial``, ``complete``, ``frame_scale``). Queries, labels
    and grids are drawn on the CPU (the same numbers on every device), then moved to ``device``."""
    bce = nn.functional.binary_cross_entropy_with_logits
    if preset.method == "hyper":
        partial = torch.from_numpy(batch["partial"])
        complete = torch.from_numpy(batch["complete"])
        queries = sample_queries(complete, preset.queries, preset, generator)
        labels = near_surface_labels(queries, complete, label_voxels(preset, batch["frame_scale"]))
        logits = model(partial.to(device), queries.to(device))
        return bce(logits, labels.to(device))
    inputs = occupancy_batch(batch["partial"]).to(device)
    targets = occupancy_batch(batch["complete"]).squeeze(1).to(device)
    return bce(model(inputs, generator=generator), targets)


VOXEL_THRESHOLDS = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
CALIBRATION_SHAPES = 32


def calibrate_voxel_threshold(
    model: nn.Module,
    preset: CompletionPreset,
    dataset: CompletionDataset,
    count: int = CALIBRATION_SHAPES,
) -> float:
    """The occupancy threshold of :data:`VOXEL_THRESHOLDS` with the best mean Jaccard on the
    first ``count`` training shapes (ground-truth frame; Jaccard of the thresholded 40³ grid).

    A voxel network trained with plain BCE on a grid that is ~95 % empty predicts
    probabilities well below 0.5 on most surface cells, so 0.5 keeps almost nothing; picking
    the threshold on training shapes is the calibration any user of such a model does.
    """
    from kdpe_gym.grasping.completion.completers import completer_for
    from kdpe_gym.grasping.completion.metrics import grid_jaccard

    completer = completer_for(model.eval(), preset, {"frame_refinements": 0})
    scores = np.zeros(len(VOXEL_THRESHOLDS))
    for index in range(min(count, len(dataset))):
        item = dataset[index]
        mean, _ = completer.probabilities(item["partial"], seed=index)
        truth = occupancy_grid(item["complete"], GRID_SIZE)
        for k, threshold in enumerate(VOXEL_THRESHOLDS):
            scores[k] += grid_jaccard(mean > threshold, truth)
    model.train()
    return float(VOXEL_THRESHOLDS[int(np.argmax(scores))])


SAMPLING_THRESHOLDS = (0.5, 0.6, 0.7, 0.85)
"""Candidate τ of a HyperCompletion model's sampler; 0.85 is the thesis' value."""


def calibrate_sampling_threshold(
    model: nn.Module,
    preset: CompletionPreset,
    dataset: CompletionDataset,
    count: int = CALIBRATION_SHAPES,
) -> float:
    """The sampler threshold τ of :data:`SAMPLING_THRESHOLDS` with the best mean Jaccard on the
    first ``count`` training shapes (the preset's sampler, ground-truth frame; an empty
    completion scores 0).

    The thesis' τ = 0.85 belongs to a model trained for ~10⁵ steps. A model trained for a CPU
    budget is less confident on the true surface, and at 0.85 it keeps a few thousand points or
    none (measured on ``cpu-small``: 2 200 kept of 16 384 start points, Jaccard 0.11 against
    0.25 at τ = 0.5). The voxel baselines' occupancy thresholds are calibrated on training
    shapes for the same reason, so every method's cut-off is chosen the same way, never on the
    evaluation splits.
    """
    from dataclasses import replace

    from kdpe_gym.grasping.completion.completers import HyperCompleter
    from kdpe_gym.grasping.completion.metrics import jaccard

    completers = [
        HyperCompleter(model.eval(), replace(preset.sampling, threshold=t), frame_refinements=0)
        for t in SAMPLING_THRESHOLDS
    ]
    scores = np.zeros(len(SAMPLING_THRESHOLDS))
    for index in range(min(count, len(dataset))):
        item, frame = dataset[index], dataset.frame(index)
        partial = frame.to_world(item["partial"])
        for k, completer in enumerate(completers):
            completion = completer.complete(partial, seed=index, frame=frame)
            if len(completion.normalised):
                scores[k] += jaccard(completion.normalised, item["complete"])
    model.train()
    return float(SAMPLING_THRESHOLDS[int(np.argmax(scores))])


@dataclass
class TrainingResult:
    """What :func:`train_completion` did: the checkpoint, its step, the last mean loss, the
    training CPU seconds spent in all (across resumes)."""

    out: Path
    step: int
    loss: float | None
    cpu_seconds: float = 0.0


def _epoch_order(size: int, seed: int, epoch: int) -> torch.Tensor:
    return torch.randperm(
        size, generator=torch.Generator().manual_seed(derived_seed(seed, 1, epoch))
    )


HEAD_PREFIXES = ("weight_heads.", "scale_heads.", "bias_heads.")
"""HyperCompletion's parameters that write the implicit network (the rest is its encoder)."""


def make_optimizer(model: nn.Module, preset: CompletionPreset) -> torch.optim.Adam:
    """Adam over the model: one group at ``preset.lr``, or, with ``preset.encoder_lr``, the
    encoder at that rate and HyperCompletion's heads at ``preset.lr`` (groups: encoder, heads)."""
    if preset.encoder_lr is None:
        return torch.optim.Adam([{"params": list(model.parameters()), "base_lr": preset.lr}])
    named = list(model.named_parameters())
    heads = [p for n, p in named if n.startswith(HEAD_PREFIXES)]
    encoder = [p for n, p in named if not n.startswith(HEAD_PREFIXES)]
    if not heads:
        raise InputError(f"encoder_lr needs a model with hypernetwork heads, not {preset.method}")
    return torch.optim.Adam(
        [
            {"params": encoder, "base_lr": preset.encoder_lr},
            {"params": heads, "base_lr": preset.lr},
        ]
    )


def set_rates(optimizer: torch.optim.Optimizer, preset: CompletionPreset, step: int) -> None:
    """Each group's rate at (0-based) ``step``: its base rate, ramped linearly over the first
    ``preset.warmup_steps`` steps; a function of the step alone, so a resume needs no state."""
    ramp = 1.0 if step >= preset.warmup_steps else (step + 1) / preset.warmup_steps
    for group in optimizer.param_groups:
        group["lr"] = group.setdefault("base_lr", preset.lr) * ramp


def train_completion(
    data: str | Path,
    out: str | Path,
    preset: CompletionPreset,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    threads: int | None = None,
    device: str = "cpu",
    cpu_budget: float | None = None,
    snapshot_every: int | None = None,
    calibration_data: str | Path | None = None,
) -> TrainingResult:
    """Train ``preset`` on the ``train`` split of the dataset at ``data``; checkpoint to ``out``.

    An existing checkpoint folder is refused unless ``resume`` (continue to ``preset.steps``:
    the rest of the preset must match) or ``overwrite``. ``device``: where the network runs
    (``cpu``, ``cuda``); the random draws stay on the CPU, so they do not depend on it.
    ``cpu_budget``: stop after the step at which the loop's CPU seconds reach it (the step
    reached is in the result and the checkpoint; the weights at a step do not depend on the
    budget). ``snapshot_every``: keep a calibrated copy every so many steps. ``calibration_data``:
    a completion-data folder whose ``train`` split chooses the thresholds (default: the
    first training shapes).
    """
    from tqdm import tqdm

    out = Path(out)
    dataset = CompletionDataset(data, splits=("train",))
    calibration_set = (
        dataset if calibration_data is None else CompletionDataset(calibration_data, ("train",))
    )
    if cpu_budget is not None and not cpu_budget > 0:
        raise InputError(f"the CPU budget must be a positive number of seconds, got {cpu_budget}")
    if snapshot_every is not None and snapshot_every < 1:
        raise InputError(f"snapshot_every must be at least 1 step, got {snapshot_every}")
    if len(dataset) < preset.batch_size:
        raise InputError(
            f"{data} has {len(dataset)} training shapes, fewer than one batch ({preset.batch_size})"
        )
    if threads is not None:
        torch.set_num_threads(threads)
    start, history, cpu_seconds = 0, [], 0.0
    if (out / CONFIG_FILE).is_file() and not overwrite:
        if not resume:
            raise InputError(
                f"{out} holds a checkpoint; pass --resume to continue it or --overwrite"
            )
        saved = CompletionPreset.from_json(read_config(out)["preset"])
        if saved.with_overrides(steps=preset.steps) != preset:
            raise InputError(
                f"{out} was trained with {saved}, not {preset}; resume with the same preset"
            )
        model, _, start = load_model(out, device)
        model.train()
        state = torch.load(out / STATE_FILE, weights_only=False)
        optimizer = make_optimizer(model, preset)
        optimizer.load_state_dict(state["optimizer"])
        history = list(state["history"])
        cpu_seconds = float(state.get("cpu_seconds", 0.0))
    else:
        model = new_model(preset).to(device).train()
        optimizer = make_optimizer(model, preset)
    per_epoch = len(dataset) // preset.batch_size
    window: list[float] = []
    last = history[-1]["loss"] if history else None

    def save(step: int, calibration: dict[str, float] | None = None) -> None:
        nonlocal window
        if window:
            history.append(
                {"step": step, "loss": float(np.mean(window)), "cpu_seconds": cpu_seconds}
            )
            window = []
        save_checkpoint(
            out,
            model,
            preset,
            step,
            {"optimizer": optimizer.state_dict(), "history": history, "cpu_seconds": cpu_seconds},
            calibration,
            {"cpu_seconds": cpu_seconds},
        )
        tmp = out / (LOG_FILE + ".tmp")
        tmp.write_text(json.dumps(history, indent=1))
        os.replace(tmp, out / LOG_FILE)

    bar = tqdm(
        total=preset.steps, initial=start, desc=f"train {preset.method}", disable=not progress
    )
    order = None
    reached = max(start, preset.steps)
    for step in range(start, preset.steps):
        if cpu_budget is not None and cpu_seconds >= cpu_budget:
            reached = step
            break
        began = time.process_time()
        epoch, position = divmod(step, per_epoch)
        if order is None or position == 0 or step == start:
            order = _epoch_order(len(dataset), preset.seed, epoch)
        rows = order[position * preset.batch_size : (position + 1) * preset.batch_size]
        batch = dataset.stack(rows.numpy(), keys=("partial", "complete", "frame_scale"))
        generator = torch.Generator().manual_seed(derived_seed(preset.seed, 2, step))
        loss = training_loss(model, preset, batch, generator, device)
        set_rates(optimizer, preset, step)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_value_(model.parameters(), preset.clip_value)
        optimizer.step()
        window.append(float(loss.detach()))
        cpu_seconds += time.process_time() - began
        last = window[-1]
        bar.update(1)
        bar.set_postfix(loss=f"{np.mean(window[-50:]):.4f}", cpu=f"{cpu_seconds / 60:.1f}m")
        spent = cpu_budget is not None and cpu_seconds >= cpu_budget
        if (step + 1) % preset.save_every == 0 or step + 1 == preset.steps or spent:
            save(step + 1)
        if snapshot_every is not None and (step + 1) % snapshot_every == 0:
            _snapshot(out, model, preset, step + 1, calibration_set, cpu_seconds)
    bar.close()
    save(reached, calibrate(model, preset, calibration_set))
    return TrainingResult(out=out, step=reached, loss=last, cpu_seconds=cpu_seconds)


def calibrate(
    model: nn.Module, preset: CompletionPreset, dataset: CompletionDataset
) -> dict[str, float]:
    """The checkpoint's calibration entry: the voxel threshold or the sampler's τ, chosen on
    the first shapes of ``dataset``."""
    if preset.method in ("varley", "usn"):
        return {"voxel_threshold": calibrate_voxel_threshold(model, preset, dataset)}
    return {"sampling_threshold": calibrate_sampling_threshold(model, preset, dataset)}


def snapshot_path(out: str | Path, step: int) -> Path:
    """The folder of a run's snapshot at ``step``."""
    return Path(out) / SNAPSHOT_DIR / f"step-{step:07d}"


def _snapshot(
    out: Path,
    model: nn.Module,
    preset: CompletionPreset,
    step: int,
    dataset: CompletionDataset,
    cpu_seconds: float,
) -> None:
    """A calibrated, loadable copy of the model at ``step`` (no optimizer state), written to a
    temporary folder and renamed, so a snapshot folder is always complete."""
    target = snapshot_path(out, step)
    tmp = target.with_name(target.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    save_checkpoint(
        tmp,
        model,
        preset,
        step,
        None,
        calibrate(model, preset, dataset),
        {"cpu_seconds": cpu_seconds},
    )
    shutil.rmtree(target, ignore_errors=True)
    os.replace(tmp, target)
    model.train()


def snapshots(out: str | Path) -> list[tuple[int, float, Path]]:
    """(step, training CPU seconds, folder) of every snapshot of the run at ``out``, by step."""
    found = []
    for folder in sorted((Path(out) / SNAPSHOT_DIR).glob("step-*")):
        if folder.suffix == ".tmp" or not (folder / CONFIG_FILE).is_file():
            continue
        config = read_config(folder)
        found.append((int(config["step"]), float(config["training"]["cpu_seconds"]), folder))
    return found
