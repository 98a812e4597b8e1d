"""``kdpe-gym bench`` and ``kdpe-gym report``."""

from __future__ import annotations

import argparse
from pathlib import Path

from kdpe_gym.benchmark.config import PRESETS, BenchConfig, SamplerSpec, parse_checkpoints
from kdpe_gym.benchmark.executors import EXECUTORS, run_benchmark
from kdpe_gym.benchmark.report import write_report
from kdpe_gym.benchmark.store import ResultStore


def _csv(text: str) -> tuple[str, ...]:
    return tuple(s.strip() for s in text.split(",") if s.strip())


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """Merge a preset with the explicitly given flags (flags win)."""
    tasks = _csv(args.tasks)
    values: dict = dict(PRESETS[args.preset]) if args.preset else {}
    explicit = {
        "methods": _csv(args.methods) if args.methods else None,
        "episodes": args.episodes,
        "repeats": args.repeats,
        "population": args.population,
        "sampler": SamplerSpec.parse(args.sampler) if args.sampler else None,
        "max_steps": args.max_steps,
        "obs_mode": args.obs_mode,
        "base_seed": args.base_seed,
        "videos": args.videos,
        "device": args.device,
        "threads": args.threads,
    }
    values.update({k: v for k, v in explicit.items() if v is not None})
    return BenchConfig(
        tasks=tasks,
        checkpoints=tuple(parse_checkpoints(args.checkpoints, list(tasks))),
        perturbed=args.perturbed,
        **values,
    )


def _bench(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    store = ResultStore.open(args.out, config, resume=args.resume, overwrite=args.overwrite)
    ran = run_benchmark(
        config,
        store,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        shard_size=args.shard_size,
        processes=args.processes,
    )
    print(f"ran {ran} episodes; records in {store.path}")
    print(write_report(args.out))
    return 0


def bench_from_args(argv: list[str]) -> str:
    """Run ``kdpe-gym bench`` with these arguments, resuming the run in ``--out`` if it holds
    one; returns the report."""
    parser = argparse.ArgumentParser(prog="kdpe-gym")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["bench", *argv])
    config = config_from_args(args)
    resume = (Path(args.out) / "run.json").exists()
    store = ResultStore.open(args.out, config, resume=resume)
    run_benchmark(
        config,
        store,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        shard_size=args.shard_size,
        processes=args.processes,
    )
    return write_report(args.out)


def _report(args: argparse.Namespace) -> int:
    print(write_report(args.run_dir))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench`` and ``report`` to the ``kdpe-gym`` command line."""
    defaults = BenchConfig.__dataclass_fields__
    bench = subparsers.add_parser(
        "bench",
        help="seeded rollout benchmark of DP / KDPE / Tr-KDPE / KDPE-OOD",
        description="Evaluate checkpoints with every selection method on identical scenes and "
        "noise; records go to RUN_DIR/records.jsonl (resumable), the report beside them.",
    )
    bench.add_argument("--tasks", required=True, help="comma-separated, e.g. Lift,Can")
    bench.add_argument(
        "--checkpoints",
        required=True,
        help="comma-separated TASK/QUALITY=PATH (QUALITY=PATH with a single task)",
    )
    bench.add_argument("--methods", help="default: dp,kdpe,tr-kdpe,kdpe-ood")
    bench.add_argument("--preset", choices=sorted(PRESETS), help="paper (GPU) or quick (CPU)")
    bench.add_argument("--episodes", type=int, help=f"default {defaults['episodes'].default}")
    bench.add_argument("--repeats", type=int, help="repeats of the stochastic DP baseline")
    bench.add_argument("--population", type=int, help="trajectories per decision (N)")
    bench.add_argument("--perturbed", action="store_true", help="use the -ColorShift-v0 twins")
    bench.add_argument("--sampler", help="ddim:10 or ddpm:100")
    bench.add_argument("--max-steps", type=int, help="episode horizon (default: the task's)")
    bench.add_argument("--obs-mode", choices=["low_dim", "image", "both"])
    bench.add_argument("--base-seed", type=int, help="env seed of episode 0")
    bench.add_argument("--videos", type=int, help="videos per checkpoint and method")
    bench.add_argument("--device", help="torch device of the policies (cpu, cuda)")
    bench.add_argument("--threads", type=int, help="torch CPU threads (same in every executor)")
    bench.add_argument("--workers", type=int, default=1, help="vector-env worker processes")
    bench.add_argument(
        "--processes",
        type=int,
        default=1,
        help="local policy processes side by side (each with --threads torch threads and its "
        "own vector env); records are identical for any number",
    )
    bench.add_argument("--executor", choices=EXECUTORS, default="local")
    bench.add_argument("--address", help="Ray cluster address (with --executor ray)")
    bench.add_argument("--shard-size", type=int, default=4, help="episodes per Ray task")
    bench.add_argument("--out", type=Path, required=True, help="run directory")
    mode = bench.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue the run in --out")
    mode.add_argument("--overwrite", action="store_true", help="discard the run in --out")
    bench.set_defaults(func=_bench)

    report = subparsers.add_parser(
        "report", help="rebuild a benchmark's table, CSV and plot from its records"
    )
    report.add_argument("run_dir", type=Path)
    report.set_defaults(func=_report)


__all__ = ["config_from_args", "register"]
