"""``kdpe-gym bench``, ``kdpe-gym report`` and ``kdpe-gym replay``."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from kdpe_gym.benchmark.config import (
    PRESETS,
    BenchConfig,
    SamplerSpec,
    parse_artifacts,
    parse_checkpoints,
    parse_sweep,
    sweep_columns,
)
from kdpe_gym.benchmark.executors import EXECUTORS, run_benchmark
from kdpe_gym.benchmark.families import family_for_env, family_spec
from kdpe_gym.benchmark.methods import import_plugins
from kdpe_gym.benchmark.report import write_report
from kdpe_gym.benchmark.store import ResultStore
from kdpe_gym.errors import InputError


def _csv(text: str) -> tuple[str, ...]:
    return tuple(s.strip() for s in text.split(",") if s.strip())


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """Merge a preset with the explicitly given flags (flags win)."""
    tasks = _csv(args.tasks)
    if not tasks:
        raise InputError("--tasks names no task (e.g. --tasks Lift or --tasks GraspPartialView)")
    import_plugins(_csv(args.plugins or ""))
    families = {family_for_env(BenchConfig.env_id_of(t, args.perturbed)) for t in tasks}
    if len(families) > 1:
        raise InputError(
            f"--tasks mixes env families ({', '.join(sorted(families))}): run one at a time"
        )
    family = families.pop()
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
    values.setdefault("methods", family_spec(family).default_methods)
    if args.checkpoints:
        columns = parse_checkpoints(args.checkpoints, list(tasks))
        sweep = parse_sweep(args.sweep)
        if sweep is not None:
            key, options = sweep
            columns = [
                dataclasses.replace(c, quality=f"{c.quality} {v}", env_kwargs=((key, v),))
                for c in columns
                for v in options
            ]
    else:
        columns = sweep_columns(list(tasks), parse_sweep(args.sweep))
    return BenchConfig(
        tasks=tasks,
        checkpoints=tuple(columns),
        perturbed=args.perturbed,
        artifacts=parse_artifacts(args.artifacts),
        options=dict(_options(args.option or [])),
        plugins=_csv(args.plugins or ""),
        mh_horizon=not args.no_mh_horizon,
        **values,
    )


def _options(items: list[str]) -> list[tuple[str, object]]:
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"--option takes KEY=VALUE, got {item!r}")
        try:
            out.append((key, json.loads(value)))
        except json.JSONDecodeError:
            out.append((key, value))
    return out


def run_bench(
    config: BenchConfig,
    out: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    workers: int = 1,
    processes: int = 1,
    executor: str = "local",
    address: str | None = None,
    shard_size: int = 4,
    progress: bool = True,
) -> str:
    """Run (or resume) a benchmark into ``out`` and return its report: what ``kdpe-gym bench``
    does, as a typed call (the main job uses it)."""
    store = ResultStore.open(out, config, resume=resume, overwrite=overwrite)
    run_benchmark(
        config,
        store,
        workers=workers,
        executor=executor,
        address=address,
        shard_size=shard_size,
        processes=processes,
        progress=progress,
    )
    return write_report(out)


def _bench(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    report = run_bench(
        config,
        args.out,
        resume=args.resume,
        overwrite=args.overwrite,
        workers=args.workers,
        processes=args.processes,
        executor=args.executor,
        address=args.address,
        shard_size=args.shard_size,
    )
    print(f"records in {Path(args.out) / 'records.jsonl'}")
    print(report)
    return 0


def _report(args: argparse.Namespace) -> int:
    print(write_report(args.run_dir))
    return 0


def _replay(args: argparse.Namespace) -> int:
    from kdpe_gym.benchmark.replay import replay_episode

    result = replay_episode(
        args.run_dir, args.episode, method=args.method, repeat=args.repeat, column=args.column
    )
    spec = result.spec
    print(
        f"{spec.method} repeat {spec.repeat} episode {spec.episode} of {spec.task} "
        f"{spec.quality} (env seed {spec.env_seed}): {result.message}"
    )
    return 0 if result.identical else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench``, ``report`` and ``replay`` to the ``kdpe-gym`` command line."""
    defaults = BenchConfig.__dataclass_fields__
    bench = subparsers.add_parser(
        "bench",
        help="seeded benchmark of methods on any env family (KDPE, grasping, retrieval)",
        description="Evaluate methods on identical scenes and noise; records go to "
        "RUN_DIR/records.jsonl (resumable), the report beside them.",
    )
    bench.add_argument("--tasks", required=True, help="comma-separated, e.g. Lift,Can")
    bench.add_argument(
        "--checkpoints",
        help="comma-separated TASK/QUALITY=PATH (QUALITY=PATH with a single task); several "
        "checkpoints with one TASK/QUALITY (training seeds) share a column. Needed by methods "
        "that evaluate a policy (dp, kdpe, …)",
    )
    bench.add_argument(
        "--methods",
        help="comma-separated method names (default: the family's; manipulation: "
        "dp,kdpe,tr-kdpe,kdpe-ood); see kdpe_gym.benchmark.methods",
    )
    bench.add_argument(
        "--sweep",
        help="KEY=V1,V2: one column per value of an env keyword "
        "(split=train,holdout_views,holdout_models; shots=1,5)",
    )
    bench.add_argument(
        "--artifacts", help="METHOD=PATH,...: the models of methods that bring their own"
    )
    bench.add_argument(
        "--option",
        action="append",
        metavar="KEY=VALUE",
        help="an agent setting every builder receives (repeatable; e.g. alpha=0.5)",
    )
    bench.add_argument(
        "--plugins",
        help="comma-separated modules imported first in every process (they register "
        "methods, families and env ids)",
    )
    bench.add_argument(
        "--no-mh-horizon",
        action="store_true",
        help="evaluate mh columns at the task's ph horizon instead of the thesis' mh horizon "
        "(Lift/Can/Square: 500 instead of 400)",
    )
    bench.add_argument("--preset", choices=sorted(PRESETS), help="paper (GPU) or quick (CPU)")
    bench.add_argument("--episodes", type=int, help=f"default {defaults['episodes'].default}")
    bench.add_argument("--repeats", type=int, help="repeats of the stochastic DP baseline")
    bench.add_argument("--population", type=int, help="trajectories per decision (N)")
    bench.add_argument("--perturbed", action="store_true", help="use the -ColorShift-v0 twins")
    bench.add_argument("--sampler", help="ddim:10 or ddpm:100")
    bench.add_argument(
        "--max-steps",
        type=int,
        help="episode horizon for every column (default: the task's; mh columns: its mh horizon)",
    )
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

    replay = subparsers.add_parser(
        "replay",
        help="re-run one recorded benchmark episode and compare it with its record",
        description="Replay one episode of RUN_DIR from the run's stored settings (run.json) "
        "and compare the new record with the stored one, timing fields excluded. Prints "
        "'identical' or the first differing field (for per-decision choices, the first "
        "decision where the runs part); exit 0 when identical, 1 when they differ.",
    )
    replay.add_argument("run_dir", type=Path, help="a kdpe-gym bench --out directory")
    replay.add_argument("--episode", type=int, required=True, help="the episode index (0, 1, …)")
    replay.add_argument("--method", help="the episode's method (needed when the run has several)")
    replay.add_argument("--repeat", type=int, help="the repeat of a stochastic method")
    replay.add_argument("--column", help="a report column ('Lift ph') or a checkpoint path")
    replay.set_defaults(func=_replay)


__all__ = ["config_from_args", "register", "run_bench"]
