"""``kdpe-gym`` sub-commands of shape completion: completion-data, train-completion,
eval-completion, completion-figures, completion-report.

Bad input raises :class:`~kdpe_gym.errors.InputError`, which the CLI prints as one line (exit 2);
Ctrl-C keeps every finished shard or checkpoint and says how to resume (exit 130).
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

from kdpe_gym.commands import interruptible
from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.sources import SPLITS

SOURCES = ("grasp-env", "primitives")
EVAL_START_POINTS = 32768
"""eval-completion's HyperCompletion start points: about 10⁵ kept points at τ = 0.85 (measured
~85 000 with the cpu-small model), the thesis' "generated number of points 1e5"."""
EVAL_OUTPUT_POINTS = 16384
"""eval-completion's HyperCompletion output size: the thesis' 16384 (``metrics.JACCARD_POINTS``);
a perfect 4096-point completion scores 0.82 Jaccard, a perfect 16384-point one 0.92."""
INTERRUPTED = "interrupted: finished work is kept; rerun the same command with --resume"
"""What a Ctrl-C prints (exit 130): finished shards and the last checkpoint are on disk."""


def make_source(args: argparse.Namespace):
    """The shape source the flags name."""
    if args.source == "primitives":
        from kdpe_gym.grasping.completion.sources import PrimitiveSource

        return PrimitiveSource(num_points=args.num_points)
    from kdpe_gym.grasping.completion.grasp_source import GraspEnvSource

    return GraspEnvSource(objects=args.objects, num_points=args.num_points)


def _completion_data(args: argparse.Namespace) -> int:
    from kdpe_gym.grasping.completion.data import DataPlan, generate_dataset

    plan = DataPlan(
        {
            "train": args.train,
            "holdout_views": args.holdout_views,
            "holdout_models": args.holdout_models,
        },
        seed=args.seed,
        shard_size=args.shard_size,
    )
    out = generate_dataset(
        make_source(args),
        plan,
        args.out,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=not args.quiet,
    )
    print(f"completion dataset complete: {out}")
    return 0


def _train_completion(args: argparse.Namespace) -> int:
    from kdpe_gym.grasping.completion.presets import get_preset, widened_hyper
    from kdpe_gym.grasping.completion.training import train_completion

    preset = get_preset(args.method, args.preset)
    if args.bias_spread is not None:
        if args.method != "hyper":
            raise InputError("--bias-spread applies to --method hyper only")
        preset = preset.with_overrides(model=replace(preset.model, bias_spread=args.bias_spread))
    if args.encoder_width is not None or args.implicit_dims is not None:
        if args.method != "hyper":
            raise InputError("--encoder-width and --implicit-dims apply to --method hyper only")
        preset = preset.with_overrides(
            model=widened_hyper(preset.model, args.encoder_width, args.implicit_dims)
        )
    preset = preset.with_overrides(
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        save_every=args.save_every,
        queries=args.queries,
        label_voxel=args.label_voxel,
        encoder_lr=args.encoder_lr,
        warmup_steps=args.warmup_steps,
        off_cube=args.off_cube,
    )
    result = train_completion(
        args.data,
        args.out,
        preset,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=not args.quiet,
        threads=args.threads,
        device=args.device,
        cpu_budget=None if args.cpu_minutes is None else 60.0 * args.cpu_minutes,
        snapshot_every=args.snapshot_every,
        calibration_data=args.calibrate_on,
    )
    print(
        f"checkpoint: {result.out} (step {result.step}, last loss {result.loss}, "
        f"{result.cpu_seconds / 60:.1f} training CPU-min)"
    )
    return 0


def _int_tuple(text: str) -> tuple[int, ...]:
    """``"64,64,64"`` → ``(64, 64, 64)``; argparse reports anything else in one line."""
    try:
        values = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected positive widths, got {text!r}")
    return values


def _parse_models(text: str) -> list[tuple[str, str]]:
    pairs = []
    for item in filter(None, (t.strip() for t in text.split(","))):
        name, sep, path = item.partition("=")
        if not sep or not path:
            raise InputError(
                f"--models takes NAME=CHECKPOINT pairs separated by commas, got {item!r}"
            )
        pairs.append((name, path))
    return pairs


def _eval_completion(args: argparse.Namespace) -> int:
    import torch

    from kdpe_gym.grasping.completion.completers import completer_from_checkpoint
    from kdpe_gym.grasping.completion.evaluation import evaluate_on_dataset, summary_table

    torch.set_num_threads(args.threads)
    splits = tuple(s for s in args.splits.split(",") if s)
    records = []
    if args.partial:
        records += evaluate_on_dataset(None, args.data, splits, args.limit, progress=not args.quiet)
    for name, path in _parse_models(args.models):
        options = {
            "sampler": args.sampler,
            "start_points": args.start_points,
            "output_points": args.output_points,
        }
        completer = completer_from_checkpoint(path, options)
        for record in evaluate_on_dataset(
            completer, args.data, splits, args.limit, args.frame, progress=not args.quiet
        ):
            records.append({**record, "method": name})
    table = summary_table(records)
    print(table)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(
            json.dumps({"records": records, "table": table, "frame": args.frame}, indent=1)
        )
        os.replace(tmp, out)
    return 0


def _completion_figures(args: argparse.Namespace) -> int:
    from kdpe_gym.grasping.completion.figures import episode_figures

    seeds = [int(s) for s in args.seeds.split(",") if s]
    for path in episode_figures(
        args.checkpoint, seeds, args.out, split=args.split, confidence=not args.plain
    ):
        print(path)
    return 0


def _completion_report(args: argparse.Namespace) -> int:
    from kdpe_gym.grasping.completion.report import write_report

    print(write_report(Path(args.run_dir)))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add completion-data, train-completion, eval-completion and completion-figures."""
    data = subparsers.add_parser(
        "completion-data", help="generate (partial, complete) cloud pairs for shape completion"
    )
    data.add_argument("--out", required=True, help="dataset folder")
    data.add_argument(
        "--source",
        choices=SOURCES,
        default="grasp-env",
        help="grasp env objects and camera, or trimesh primitives",
    )
    data.add_argument(
        "--objects",
        default="procedural",
        help="grasp env object set (procedural, robosuite, a folder)",
    )
    data.add_argument("--train", type=int, default=800, help="samples of the train split")
    data.add_argument(
        "--holdout-views", type=int, default=100, help="samples of the holdout-views split"
    )
    data.add_argument(
        "--holdout-models", type=int, default=100, help="samples of the holdout-models split"
    )
    data.add_argument("--num-points", type=int, default=2048, help="partial points per sample")
    data.add_argument("--seed", type=int, default=0, help="base env seed")
    data.add_argument("--shard-size", type=int, default=64, help="samples per shard file")
    mode = data.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue an interrupted generation")
    mode.add_argument("--overwrite", action="store_true", help="replace an existing folder")
    data.add_argument("--quiet", action="store_true", help="no progress bar")
    data.set_defaults(func=interruptible(_completion_data, INTERRUPTED))

    train = subparsers.add_parser("train-completion", help="train HyperCompletion, Varley or USN")
    train.add_argument("--method", required=True, choices=("hyper", "varley", "usn"))
    train.add_argument("--data", required=True, help="a completion-data folder")
    train.add_argument("--out", required=True, help="checkpoint folder")
    train.add_argument("--preset", default="cpu-small", choices=("cpu-small", "paper"))
    train.add_argument("--steps", type=int, help="override the preset's steps")
    train.add_argument("--batch-size", type=int, help="override the preset's batch size")
    train.add_argument("--lr", type=float, help="override the preset's learning rate")
    train.add_argument("--seed", type=int, help="override the preset's seed")
    train.add_argument(
        "--queries", type=int, help="override the preset's queries per shape (hyper)"
    )
    train.add_argument(
        "--label-voxel",
        type=float,
        help="hyper: side of the voxel that labels a query, in the preset's label units",
    )
    train.add_argument(
        "--encoder-lr", type=float, help="hyper: the encoder's own learning rate (heads: --lr)"
    )
    train.add_argument(
        "--warmup-steps", type=int, help="ramp every learning rate up linearly over these steps"
    )
    train.add_argument(
        "--bias-spread",
        type=float,
        help="hyper: start the implicit network's first-layer breakpoints this far out "
        "(HyperConfig.bias_spread; default 0)",
    )
    train.add_argument(
        "--off-cube",
        choices=("clamp", "resample"),
        help="near-surface queries pushed out of the unit cube: clamp onto its faces "
        "(default) or draw their offset again",
    )
    train.add_argument(
        "--encoder-width",
        type=float,
        help="hyper: scale the encoder's widths (grouper, transformer, global head) by this factor",
    )
    train.add_argument(
        "--implicit-dims",
        type=_int_tuple,
        help="hyper: hidden widths of the generated implicit network, e.g. 64,64,64",
    )
    train.add_argument("--save-every", type=int, help="steps between checkpoints")
    train.add_argument(
        "--cpu-minutes",
        type=float,
        help="stop once the training loop has used this much CPU time (equal-compute runs)",
    )
    train.add_argument(
        "--snapshot-every", type=int, help="keep a calibrated copy every N steps (learning curves)"
    )
    train.add_argument(
        "--calibrate-on",
        help="a completion-data folder (another --seed) whose train split chooses the thresholds",
    )
    train.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    train.add_argument("--device", default="cpu", help="torch device of the network (cpu, cuda)")
    mode = train.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    mode.add_argument("--overwrite", action="store_true", help="start over in --out")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=interruptible(_train_completion, INTERRUPTED))

    evaluate = subparsers.add_parser(
        "eval-completion",
        help="Jaccard / Chamfer / F-score of trained models per dataset split (Table 6.1)",
    )
    evaluate.add_argument("--data", required=True, help="a completion-data folder")
    evaluate.add_argument("--models", default="", help="NAME=CHECKPOINT pairs, comma-separated")
    evaluate.add_argument(
        "--partial", action="store_true", help="also score the partial cloud itself"
    )
    evaluate.add_argument("--splits", default=",".join(SPLITS), help="comma-separated splits")
    evaluate.add_argument("--limit", type=int, help="samples per split (default: all)")
    evaluate.add_argument(
        "--frame",
        choices=("gt", "estimated"),
        default="gt",
        help="normalised frame given to the model",
    )
    evaluate.add_argument(
        "--sampler",
        choices=("gradient", "grid"),
        default="gradient",
        help="HyperCompletion sampler",
    )
    evaluate.add_argument(
        "--start-points",
        type=int,
        default=EVAL_START_POINTS,
        help="HyperCompletion sampler start points (default %(default)s: ~10⁵ kept points)",
    )
    evaluate.add_argument(
        "--output-points",
        type=int,
        default=EVAL_OUTPUT_POINTS,
        help="HyperCompletion output size (default %(default)s, the thesis' evaluation)",
    )
    evaluate.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    evaluate.add_argument("--out", help="write records and table to this JSON file")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(func=interruptible(_eval_completion, INTERRUPTED))

    figures = subparsers.add_parser(
        "completion-figures",
        help="draw partial / completion / ground truth / grasp for a few episodes",
    )
    figures.add_argument("--checkpoint", required=True, help="a completion checkpoint")
    figures.add_argument(
        "--seeds", default="100000,100001,100002", help="comma-separated env seeds"
    )
    figures.add_argument("--split", default="holdout_models", choices=SPLITS)
    figures.add_argument(
        "--plain", action="store_true", help="planner order (no confidence re-ranking)"
    )
    figures.add_argument("--out", required=True, help="folder for the PNGs")
    figures.set_defaults(func=interruptible(_completion_figures, INTERRUPTED))

    report = subparsers.add_parser(
        "completion-report",
        help="Table 6.1 and grasp success from a `kdpe-gym bench` run on GraspPartialView",
    )
    report.add_argument("run_dir", help="the bench's --out folder (holds records.jsonl)")
    report.set_defaults(func=interruptible(_completion_report, INTERRUPTED))
