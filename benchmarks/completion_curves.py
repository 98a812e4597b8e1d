"""Completion models at equal compute: learning curves against training CPU time, and the
shape-by-shape paired comparison of the final models.

Each ``NAME=RUN`` is a ``train-completion`` folder trained with ``--snapshot-every`` (and
usually ``--cpu-minutes`` and ``--calibrate-on``). Every snapshot and the final checkpoint is
scored on the first ``--limit`` shapes of ``--curve-split`` (ground-truth frame, each model at
the threshold calibrated when it was written), beside the partial cloud itself, and the curve
of mean Jaccard against training CPU minutes is printed and plotted for all runs on one figure.
``--final-limit`` then scores the final checkpoints on the first shapes of every split and
prints, for the first run against each other one, the mean paired difference with its 95 %
percentile-bootstrap interval per split.

    python benchmarks/completion_curves.py --data runs/eq/data \
        --runs hyper=runs/eq/hyper,usn=runs/eq/usn,varley=runs/eq/varley \
        --out runs/eq/curves.json --plot runs/eq/curves.png [--limit 50] [--final-limit 100]

Scores are kept in ``--out`` as they come (written atomically), so an interrupted call resumes
where it stopped and a second call only scores what is new.

``--scoring preset`` (default) samples each HyperCompletion model as its preset does (``cpu-small``:
8192 start points, 4096 output points), as the grasp env's completers do; ``--scoring eval``
samples it as ``kdpe-gym eval-completion`` does (32768 start points, 16384 output points, the
thesis' evaluation size). Voxel models are scored the same way under both. One ``--out`` file
holds one scoring.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np
import torch

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.checkpoints import read_config
from kdpe_gym.grasping.completion.commands import EVAL_OUTPUT_POINTS, EVAL_START_POINTS
from kdpe_gym.grasping.completion.completers import completer_from_checkpoint
from kdpe_gym.grasping.completion.evaluation import evaluate_on_dataset
from kdpe_gym.grasping.completion.sources import SPLITS
from kdpe_gym.grasping.completion.training import snapshots
from kdpe_gym.statistics import paired_bootstrap_interval


def _runs(text: str) -> dict[str, Path]:
    runs = {}
    for item in filter(None, text.split(",")):
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise InputError(f"--runs entries look like NAME=RUN_DIR, got {item!r}")
        runs[name] = Path(path)
    return runs


def _load(path: Path | None) -> dict:
    if path is not None and path.is_file():
        return json.loads(path.read_text())
    return {"curves": {}, "final": {}, "scoring": None}


def _save(path: Path | None, results: dict) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(results, indent=1))
    os.replace(tmp, path)


def _points(run: Path) -> list[tuple[int, float, Path]]:
    """(step, CPU seconds, folder) of every snapshot and of the final checkpoint, once the
    run has finished (a run still training has an uncalibrated checkpoint: left out)."""
    found = snapshots(run)
    config = read_config(run)
    final = (int(config["step"]), float(config.get("training", {}).get("cpu_seconds", 0.0)), run)
    if config["calibration"] and (not found or found[-1][0] != final[0]):
        found.append(final)
    return found


SCORINGS = {
    "preset": {},
    "eval": {"start_points": EVAL_START_POINTS, "output_points": EVAL_OUTPUT_POINTS},
}


def _score(folder: Path, data: Path, split: str, limit: int, scoring: str) -> list[dict]:
    completer = completer_from_checkpoint(folder, SCORINGS[scoring])
    return evaluate_on_dataset(completer, data, (split,), limit, progress=False)


def curves(args: argparse.Namespace, runs: dict[str, Path], results: dict) -> None:
    from tqdm import tqdm

    todo = [
        (name, step, cpu, folder)
        for name, run in runs.items()
        for step, cpu, folder in _points(run)
        if str(step) not in results["curves"].get(name, {})
    ]
    for name, step, cpu, folder in tqdm(todo, desc="snapshots", disable=args.quiet):
        records = _score(folder, args.data, args.curve_split, args.limit, args.scoring)
        threshold = read_config(folder)["calibration"]
        results["curves"].setdefault(name, {})[str(step)] = {
            "cpu_seconds": cpu,
            "jaccard": [r["jaccard"] for r in records],
            "calibration": threshold,
        }
        _save(args.out, results)
    if "partial" not in results:
        partial = evaluate_on_dataset(
            None, args.data, (args.curve_split,), args.limit, progress=False
        )
        results["partial"] = [r["jaccard"] for r in partial]
        _save(args.out, results)
    print(f"\nmean Jaccard on the first {args.limit} {args.curve_split} shapes")
    print(f"(the partial cloud itself: {np.mean(results['partial']):.4f})")
    print("| run | step | training CPU min | threshold | Jaccard |")
    print("|---|---:|---:|---|---:|")
    for name in runs:
        for step, entry in sorted(results["curves"][name].items(), key=lambda kv: int(kv[0])):
            print(
                f"| {name} | {step} | {entry['cpu_seconds'] / 60:.1f} | "
                f"{json.dumps(entry['calibration'])} | {np.mean(entry['jaccard']):.4f} |"
            )


def plot(path: Path, runs: dict[str, Path], results: dict, split: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.0))
    for name in runs:
        entries = sorted(results["curves"][name].values(), key=lambda e: e["cpu_seconds"])
        minutes = [e["cpu_seconds"] / 60 for e in entries]
        axes.plot(minutes, [np.mean(e["jaccard"]) for e in entries], marker="o", label=name)
    axes.axhline(np.mean(results["partial"]), color="grey", linestyle="--", label="partial cloud")
    axes.set_xlabel("training CPU minutes (one thread)")
    axes.set_ylabel(f"mean Jaccard, {split}")
    axes.grid(alpha=0.3)
    axes.legend()
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    plt.close(figure)


def final(args: argparse.Namespace, runs: dict[str, Path], results: dict) -> None:
    for name, run in runs.items():
        for split in SPLITS:
            key = f"{name}/{split}"
            if key not in results["final"]:
                records = _score(run, args.data, split, args.final_limit, args.scoring)
                results["final"][key] = [r["jaccard"] for r in records]
                _save(args.out, results)
    names = list(runs)
    print(f"\nfinal checkpoints, first {args.final_limit} shapes per split")
    print("| run | " + " | ".join(SPLITS) + " |")
    print("|---|" + "---:|" * len(SPLITS))
    for name in names:
        means = [np.mean(results["final"][f"{name}/{s}"]) for s in SPLITS]
        print(f"| {name} | " + " | ".join(f"{m:.4f}" for m in means) + " |")
    print(f"\npaired difference {names[0]} − other, mean [95 % bootstrap interval]")
    print("| against | " + " | ".join(SPLITS) + " |")
    print("|---|" + "---|" * len(SPLITS))
    for other in names[1:]:
        cells = []
        for split in SPLITS:
            a = np.asarray(results["final"][f"{names[0]}/{split}"])
            b = np.asarray(results["final"][f"{other}/{split}"])
            d = a - b
            low, high = paired_bootstrap_interval(d)
            cells.append(f"{d.mean():+.4f} [{low:+.4f}, {high:+.4f}] (n={len(d)})")
        print(f"| {other} | " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a completion-data folder")
    parser.add_argument("--runs", required=True, help="NAME=RUN_DIR,... (first: the compared)")
    parser.add_argument("--curve-split", default="holdout_models", choices=SPLITS)
    parser.add_argument("--limit", type=int, default=50, help="shapes per snapshot score")
    parser.add_argument("--final-limit", type=int, default=0, help="shapes per split (0: skip)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, help="JSON file of the scores (resumable)")
    parser.add_argument("--plot", type=Path, help="PNG of the learning curves")
    parser.add_argument(
        "--scoring", choices=tuple(SCORINGS), default="preset", help="HyperCompletion's sampler"
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args()
    try:
        runs = _runs(args.runs)
        for run in runs.values():
            read_config(run)
        results = _load(args.out)
        stored = results.get("scoring", "preset")  # files older than the option: preset
        if stored is not None and stored != args.scoring:
            raise InputError(
                f"{args.out} holds --scoring {stored} scores; pass that or another --out"
            )
        results["scoring"] = args.scoring
    except InputError as error:
        sys.exit(f"completion_curves: error: {error}")
    torch.set_num_threads(args.threads)
    curves(args, runs, results)
    if args.plot:
        plot(args.plot, runs, results, args.curve_split)
        print(f"\nplot: {args.plot}")
    if args.final_limit:
        final(args, runs, results)


if __name__ == "__main__":
    main()
