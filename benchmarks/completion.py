"""Completion latency per method, and the gradient sampler against the naive grid.

For each trained checkpoint, completes ``--samples`` partial clouds of a completion dataset
(holdout-views split, ground-truth frame, one refinement-free pass; voxel models at their
calibrated threshold) and prints the median time
of the encoder / network pass, of the sampling stage (HyperCompletion: Algorithm 1 and the
farthest-point sampling of the kept points; voxel baselines: thresholding the 40³ grid), the
total, and the output size. Then, for HyperCompletion, the gradient sampler at several start
sizes against the naive dense grid (64³ and 128³ cells), with the Jaccard each reaches.

    python benchmarks/completion.py --data runs/completion/data \
        --models hyper=runs/completion/models/hyper,varley=...,usn=... [--samples 5] [--threads 1]

``--diagnose`` instead explains the Jaccard (:mod:`kdpe_gym.grasping.completion.diagnostics`, first
``--limit`` shapes per split, ground-truth frame): the metric's ceiling (perfect completions
drawn on the true surface), and per method the cell precision / recall, their one-cell-tolerant
versions and the completed points' distances to the true surface. ``--sweep`` sweeps the
HyperCompletion threshold τ and output size (one sampler run per shape at the lowest τ, then
each τ's kept set, which Algorithm 1 makes a subset of it; with and without the points
outside the unit cube) and the voxel models' occupancy
threshold, Jaccard per split. Both accept ``--out FILE.json`` for the records.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from kdpe_gym.grasping.completion.checkpoints import load_model
from kdpe_gym.grasping.completion.clouds import grid_centers, resample_to
from kdpe_gym.grasping.completion.completers import HyperCompleter, completer_from_checkpoint
from kdpe_gym.grasping.completion.data import CompletionDataset
from kdpe_gym.grasping.completion.diagnostics import diagnose_dataset
from kdpe_gym.grasping.completion.metrics import jaccard
from kdpe_gym.grasping.completion.sources import SPLITS
from kdpe_gym.grasping.completion.training import VOXEL_THRESHOLDS


def _samples(data: CompletionDataset, count: int):
    for index in range(min(count, len(data))):
        frame = data.frame(index)
        item = data[index]
        yield frame, frame.to_world(item["partial"]), item["complete"]


def time_completer(completer, data: CompletionDataset, count: int) -> dict[str, float]:
    """Median stage times (ms), mean output size and mean Jaccard over ``count`` samples."""
    frame, partial, _ = next(_samples(data, 1))
    completer.complete(partial, seed=0, frame=frame)  # warm-up (imports, allocator)
    encode, sample, total, points, scores = [], [], [], [], []
    for index, (frame, partial, truth) in enumerate(_samples(data, count)):
        start = time.perf_counter()
        completion = completer.complete(partial, seed=index, frame=frame)
        total.append(time.perf_counter() - start)
        encode.append(completion.timings["encode"])
        sample.append(completion.timings["sample"])
        points.append(len(completion.points))
        scores.append(
            jaccard(frame.to_normalised(completion.points), truth)
            if len(completion.points)
            else 0.0
        )
    return {
        "encode": 1000 * statistics.median(encode),
        "sample": 1000 * statistics.median(sample),
        "total": 1000 * statistics.median(total),
        "points": float(np.mean(points)),
        "jaccard": float(np.mean(scores)),
    }


def _mean_row(records: list[dict], key: str) -> list[float]:
    """Mean of ``key`` per split, then over all splits."""
    cells = [[r[key] for r in records if r["split"] == split and key in r] for split in SPLITS]
    return [float(np.mean(c)) if c else float("nan") for c in cells] + [
        float(np.mean([v for c in cells for v in c]))
    ]


CEILING_ROWS = (
    ("fps_of_gt_2048", "GT itself, FPS to 2048"),
    ("fps_of_gt_4096", "GT itself, FPS to 4096"),
    ("random_2048", "fresh surface draw, 2048 uniform points"),
    ("random_4096", "fresh surface draw, 4096 uniform points"),
    ("random_16384", "fresh surface draw, 16384 uniform points"),
    ("fps_of_surface_2048", "fresh dense draw, FPS to 2048"),
    ("fps_of_surface_4096", "fresh dense draw, FPS to 4096"),
    ("fps_of_surface_16384", "fresh dense draw, FPS to 16384 (thesis sampler)"),
    ("surface_cells", "every cell the true surface crosses"),
    ("band_fps_4096", "perfect model of the 5 mm labels, FPS to 4096"),
    ("band_fps_16384", "perfect model of the 5 mm labels, FPS to 16384"),
    ("ref_band_fps_16384", "perfect model of the reference's 0.005 labels, FPS to 16384"),
    ("fps_of_surface_16384_sphere_frame", "FPS to 16384, reference code's frame"),
)
METHOD_COLUMNS = (
    "jaccard",
    "precision",
    "recall",
    "precision_1cell",
    "recall_1cell",
    "outside",
    "error_median",
    "error_within_half_cell",
    "error_within_cell",
    "jaccard_sphere_frame",
)


def diagnose(args: argparse.Namespace, models: dict[str, str]) -> list[dict]:
    """The metric's ceiling and each method's cell precision / recall and point errors."""
    completers = {
        name: completer_from_checkpoint(path, {"frame_refinements": 0})
        for name, path in models.items()
    }
    if "hyper" in models:
        completers["hyper 16k"] = completer_from_checkpoint(
            models["hyper"],
            {"frame_refinements": 0, "start_points": 32768, "output_points": 16384},
        )
    records = diagnose_dataset(args.data, completers, limit=args.limit)
    ceiling = [r for r in records if r["method"] == "ceiling"]
    sides = [r["label_voxel_cells"] for r in ceiling]
    print(
        f"Jaccard of perfect completions against the stored 16384-point GT (40³ grid, first "
        f"{args.limit} shapes per split); largest GT redraw error "
        f"{max(r['gt_redraw_error'] for r in ceiling):.1e}; 5 mm label voxel = "
        f"{np.median(sides):.2f} cells (median; {min(sides):.2f}–{max(sides):.2f})\n"
    )
    print("| perfect completion | " + " | ".join(SPLITS) + " | all |")
    print("|---|" + "---:|" * (len(SPLITS) + 1))
    for key, label in CEILING_ROWS:
        print(f"| {label} | " + " | ".join(f"{v:.3f}" for v in _mean_row(ceiling, key)) + " |")
    print(
        "\nPer method (all splits pooled; errors: distance to a 131072-point surface draw, "
        "in 40³ cells of 0.025)\n"
    )
    print(
        "| method | Jaccard | precision | recall | precision ±1 cell | recall ±1 cell | "
        "cells / GT cells | outside cube | median error (cells) | ≤ ½ cell | ≤ 1 cell | "
        "Jaccard, reference frame |"
    )
    print("|---|" + "---:|" * 11)
    for method in dict.fromkeys(r["method"] for r in records if r["method"] != "ceiling"):
        mine = [r for r in records if r["method"] == method and "jaccard" in r]
        mean = {k: float(np.mean([r[k] for r in mine])) for k in METHOD_COLUMNS}
        ratio = float(np.mean([r["pred_cells"] / r["gt_cells"] for r in mine]))
        print(
            f"| {method} | {mean['jaccard']:.3f} | {mean['precision']:.3f} | "
            f"{mean['recall']:.3f} | {mean['precision_1cell']:.3f} | "
            f"{mean['recall_1cell']:.3f} | {ratio:.2f} | {mean['outside']:.3f} | "
            f"{40 * mean['error_median']:.2f} | {mean['error_within_half_cell']:.3f} | "
            f"{mean['error_within_cell']:.3f} | {mean['jaccard_sphere_frame']:.3f} |"
        )
    return records


def _capped(points: np.ndarray, count: int) -> np.ndarray:
    return resample_to(points, count) if len(points) > count else points


SWEEP_THRESHOLDS, SWEEP_SIZES = (0.5, 0.7, 0.85, 0.95), (4096, 16384)


def _hyper_sweep(name: str, completer: HyperCompleter, item: dict, frame, index: int) -> list:
    """One sampler run at the lowest τ; every (τ, unit-cube-only, size) from its kept set."""
    gt = item["complete"]
    done = completer.complete(frame.to_world(item["partial"]), index, frame)
    inside = (np.abs(done.normalised) <= 0.5).all(axis=1)
    rows = []
    for tau, cube_only in itertools.product(SWEEP_THRESHOLDS, (False, True)):
        chosen = done.confidence > tau
        kept = done.normalised[chosen & inside if cube_only else chosen]
        label = f"{name} (unit cube only)" if cube_only else name
        for size in SWEEP_SIZES:
            score = jaccard(_capped(kept, size), gt) if len(kept) else 0.0
            rows.append(
                {
                    "method": label,
                    "threshold": tau,
                    "points": size,
                    "kept": len(kept),
                    "jaccard": score,
                }
            )
    return rows


def _voxel_sweep(name: str, completer, item: dict, index: int) -> list:
    """The occupancy grid once; every calibration threshold's cell-centre cloud from it."""
    mean, _ = completer.probabilities(item["partial"], index)
    rows = []
    for tau in VOXEL_THRESHOLDS:
        occupied = grid_centers()[mean.reshape(-1) > tau]
        score = jaccard(occupied, item["complete"]) if len(occupied) else 0.0
        rows.append({"method": name, "threshold": tau, "points": len(occupied), "jaccard": score})
    return rows


def sweep(args: argparse.Namespace, models: dict[str, str]) -> list[dict]:
    """Jaccard per split over the HyperCompletion threshold × output size and the voxel models'
    occupancy threshold (ground-truth frame, the first ``--limit`` shapes per split)."""
    from tqdm import tqdm

    records: list[dict] = []
    for name, path in models.items():
        model, preset, _ = load_model(path)
        if preset.method == "hyper":
            lowest = replace(
                preset.sampling,
                start_points=args.start_points,
                threshold=min(SWEEP_THRESHOLDS),
                output_points=2**62,
                unit_cube_only=False,
            )
            completer = HyperCompleter(model, lowest, frame_refinements=0)
        else:
            completer = completer_from_checkpoint(path, {"frame_refinements": 0})
        for split in SPLITS:
            data = CompletionDataset(args.data, splits=(split,))
            for index in tqdm(range(min(args.limit, len(data))), desc=f"sweep {name} {split}"):
                item, frame = data[index], data.frame(index)
                rows = (
                    _hyper_sweep(name, completer, item, frame, index)
                    if preset.method == "hyper"
                    else _voxel_sweep(name, completer, item, index)
                )
                records += [{**row, "split": split} for row in rows]
    print(
        f"Jaccard per split (first {args.limit} shapes; hyper: {args.start_points} start "
        "points, output = at most `points`)\n"
    )
    print("| method | threshold | points | kept (median) | " + " | ".join(SPLITS) + " | all |")
    print("|---|---:|---:|---:|" + "---:|" * (len(SPLITS) + 1))
    keys = dict.fromkeys(
        (r["method"], r["threshold"], r["points"] if "kept" in r else None) for r in records
    )
    for method, tau, size in keys:
        mine = [
            r
            for r in records
            if r["method"] == method
            and r["threshold"] == tau
            and (size is None or r["points"] == size)
        ]
        kept = np.median([r.get("kept", r["points"]) for r in mine])
        label = size if size is not None else "cells"
        print(
            f"| {method} | {tau} | {label} | {kept:.0f} | "
            + " | ".join(f"{v:.3f}" for v in _mean_row(mine, "jaccard"))
            + " |"
        )
    return records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--models", required=True, help="NAME=CHECKPOINT,...")
    parser.add_argument("--samples", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--diagnose", action="store_true", help="explain the Jaccard")
    mode.add_argument("--sweep", action="store_true", help="sweep thresholds and output sizes")
    parser.add_argument(
        "--limit", type=int, default=30, help="shapes per split (--diagnose, --sweep)"
    )
    parser.add_argument(
        "--start-points", type=int, default=32768, help="hyper start points (--sweep)"
    )
    parser.add_argument("--out", help="JSON file for the records (--diagnose, --sweep)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    models = dict(item.split("=", 1) for item in args.models.split(","))
    if args.diagnose or args.sweep:
        records = (diagnose if args.diagnose else sweep)(args, models)
        if args.out:
            Path(args.out).write_text(json.dumps(records, indent=1))
        return
    data = CompletionDataset(args.data, splits=("holdout_views",))

    print(
        f"Completion latency (median of {args.samples}, {args.threads} torch thread(s), "
        "ground-truth frame)\n"
    )
    print("| method | network ms | sampling ms | total ms | output points | Jaccard |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, path in models.items():
        completer = completer_from_checkpoint(path, {"frame_refinements": 0})
        row = time_completer(completer, data, args.samples)
        print(
            f"| {name} | {row['encode']:.0f} | {row['sample']:.0f} | {row['total']:.0f} | "
            f"{row['points']:.0f} | {row['jaccard']:.3f} |"
        )

    if "hyper" not in models:
        return
    calibrated = completer_from_checkpoint(models["hyper"])
    model, base = calibrated.model, calibrated.sampling  # the checkpoint's calibrated τ
    print(f"\nHyperCompletion samplers (same model and shapes, τ = {base.threshold})\n")
    print("| sampler | start points / grid | output points | sampling ms | total ms | Jaccard |")
    print("|---|---:|---:|---:|---:|---:|")
    variants = [
        ("gradient", replace(base, start_points=4096), 0),
        ("gradient", base, 0),
        ("gradient", replace(base, start_points=32768), 0),
        ("gradient", replace(base, start_points=32768, output_points=16384), 0),
        ("grid", base, 64),
        ("grid", base, 128),
    ]
    for sampler, sampling, resolution in variants:
        completer = HyperCompleter(
            model, sampling, sampler, frame_refinements=0, grid_resolution=resolution or 64
        )
        row = time_completer(completer, data, args.samples)
        size = f"{resolution}³" if sampler == "grid" else str(sampling.start_points)
        print(
            f"| {sampler} | {size} | {sampling.output_points} | {row['sample']:.0f} | "
            f"{row['total']:.0f} | "
            f"{row['jaccard']:.3f} |"
        )


if __name__ == "__main__":
    main()
