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
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np
import torch

from kdpe_gym.completion.checkpoints import load_model
from kdpe_gym.completion.completers import HyperCompleter, completer_from_checkpoint
from kdpe_gym.completion.data import CompletionDataset
from kdpe_gym.completion.metrics import jaccard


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--models", required=True, help="NAME=CHECKPOINT,...")
    parser.add_argument("--samples", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = CompletionDataset(args.data, splits=("holdout_views",))
    models = dict(item.split("=", 1) for item in args.models.split(","))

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
    model, preset, _ = load_model(models["hyper"])
    print("\nHyperCompletion samplers (same model and shapes)\n")
    print("| sampler | start points / grid | output points | sampling ms | total ms | Jaccard |")
    print("|---|---:|---:|---:|---:|---:|")
    base = preset.sampling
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
