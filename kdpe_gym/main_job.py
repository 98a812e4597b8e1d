"""The README's main job: the thesis' Lift story end to end on a CPU machine.

1. collect ``ph`` and ``mh`` Lift demonstrations with the scripted operators;
2. train a ``cpu-small`` low-dim Diffusion Policy on each;
3. benchmark DP, KDPE, Tr-KDPE and KDPE-OOD on identical seeded scenes and noise;
4. write and print the Table 8.1-style report (Markdown, CSV, bar plot, videos).

Every stage is resumable and skipped when already done, so rerunning the command after an
interruption continues where it stopped. Stages that are independent (the two collections,
the two trainings) run as parallel processes with one torch thread each: on a 2-core machine
that is faster than one process with two threads.
"""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

QUALITIES = ("ph", "mh")


@dataclass(frozen=True)
class MainJobSettings:
    """Sizes of the main job (defaults fit about 20 minutes on a 2-core CPU)."""

    task: str = "Lift"
    demos: int = 100
    train_steps: int = 3000
    episodes: int = 12
    repeats: int = 3
    population: int = 16
    sampler: str = "ddim:10"
    max_steps: int | None = None
    """Benchmark horizon; ``None``: :func:`default_max_steps`."""
    videos: int = 1
    seed: int = 0
    processes: int = 2
    """Benchmark policy processes side by side, one torch thread each (the 2 cores)."""


LIFT_MAX_STEPS = 300
"""The main job's Lift horizon: 3.3x the mean length of the scripted mh demos (90 steps),
short of robomimic's 400 so that failed episodes fit the 20-minute budget."""


def default_max_steps(task: str) -> int:
    """The benchmark horizon the main job uses for ``task`` unless told otherwise:
    :data:`LIFT_MAX_STEPS` for Lift, the task's registered (robomimic) horizon otherwise."""
    from kdpe_gym.registry import task_spec

    spec = task_spec(task)
    return LIFT_MAX_STEPS if spec.name == "Lift" else spec.horizon


def _run_parallel(commands: list[list[str]], logs: list[Path]) -> None:
    """Run the commands side by side (one torch thread each); fail if any fails."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("HF_HUB_OFFLINE", "1")
    procs = []
    for command, log in zip(commands, logs, strict=True):
        log.parent.mkdir(parents=True, exist_ok=True)
        handle = open(log, "a")
        procs.append(
            (subprocess.Popen(command, stdout=handle, stderr=subprocess.STDOUT, env=env), handle)
        )
    failed = []
    for (proc, handle), command, log in zip(procs, commands, logs, strict=True):
        code = proc.wait()
        handle.close()
        if code != 0:
            failed.append(f"`{' '.join(command)}` exited with {code} (log: {log})")
    if failed:
        raise RuntimeError("; ".join(failed))


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "kdpe_gym.cli", *args]


def run_main_job(out: Path, settings: MainJobSettings, workers: int = 1) -> str:
    """Run (or resume) every stage into ``out`` and return the Markdown report."""
    from kdpe_gym.benchmark.commands import bench_from_args
    from kdpe_gym.datasets.lerobot_io import is_complete

    out.mkdir(parents=True, exist_ok=True)
    task = settings.task
    timings: dict[str, float] = {}

    start = time.perf_counter()
    collect, logs = [], []
    for quality in QUALITIES:
        data = out / "data" / f"{task.lower()}_{quality}"
        if data.exists() and is_complete(data):
            continue
        cmd = [
            "collect",
            "--task",
            task,
            "--profile",
            quality,
            "--episodes",
            str(settings.demos),
            "--seed",
            str(settings.seed),
            "--out",
            str(data),
        ]
        collect.append(_cli(*cmd, *(["--resume"] if data.exists() else [])))
        logs.append(out / "logs" / f"collect_{quality}.log")
    print(
        f"[1/3] collecting {len(collect)} dataset(s) of {settings.demos} {task} demos", flush=True
    )
    _run_parallel(collect, logs)
    timings["collect"] = time.perf_counter() - start

    start = time.perf_counter()
    trains, logs = [], []
    for quality in QUALITIES:
        data = out / "data" / f"{task.lower()}_{quality}"
        ckpt = out / "checkpoints" / f"{task.lower()}_{quality}"
        if (ckpt / "config.json").exists() and _finished(ckpt, settings.train_steps):
            continue
        cmd = [
            "train",
            "--dataset",
            str(data),
            "--preset",
            "cpu-small",
            "--steps",
            str(settings.train_steps),
            "--out",
            str(ckpt),
        ]
        trains.append(_cli(*cmd, *(["--resume"] if ckpt.exists() else [])))
        logs.append(out / "logs" / f"train_{quality}.log")
    print(
        f"[2/3] training {len(trains)} cpu-small policy(ies), {settings.train_steps} steps",
        flush=True,
    )
    _run_parallel(trains, logs)
    timings["train"] = time.perf_counter() - start

    start = time.perf_counter()
    print("[3/3] benchmarking dp, kdpe, tr-kdpe, kdpe-ood", flush=True)
    checkpoints = ",".join(
        f"{task}/{q}={out / 'checkpoints' / f'{task.lower()}_{q}'}" for q in QUALITIES
    )
    bench_args = [
        "--tasks",
        task,
        "--checkpoints",
        checkpoints,
        "--preset",
        "quick",
        "--episodes",
        str(settings.episodes),
        "--repeats",
        str(settings.repeats),
        "--population",
        str(settings.population),
        "--sampler",
        settings.sampler,
        "--videos",
        str(settings.videos),
        "--max-steps",
        str(settings.max_steps or default_max_steps(task)),
        "--threads",
        "1",
        "--processes",
        str(settings.processes),
        "--out",
        str(out / "bench"),
    ]
    report = bench_from_args([*bench_args, "--workers", str(workers)])
    timings["bench"] = time.perf_counter() - start
    summary = ", ".join(f"{k} {v / 60:.1f} min" for k, v in timings.items())
    report += f"\n\nMain job stage times (this run): {summary}\n"
    (out / "bench" / "report.md").write_text(report)
    return report


def _finished(ckpt: Path, steps: int) -> bool:
    import json

    from kdpe_gym.training.trainer import RUN_FILE

    run = ckpt / RUN_FILE
    if not run.exists():
        return False
    return int(json.loads(run.read_text()).get("step", -1)) >= steps


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``main-job`` to the ``kdpe-gym`` command line."""
    parser = subparsers.add_parser(
        "main-job",
        help="collect ph/mh Lift demos, train two policies, benchmark the four methods",
        description=__doc__.splitlines()[0],
    )
    defaults = MainJobSettings()
    parser.add_argument("--out", type=Path, default=Path("runs/main"))
    parser.add_argument(
        "--task",
        default=defaults.task,
        help="task with a scripted expert (Lift, Can, Square, ...); Lift fits the 20 minutes",
    )
    parser.add_argument("--demos", type=int, default=defaults.demos)
    parser.add_argument("--train-steps", type=int, default=defaults.train_steps)
    parser.add_argument("--episodes", type=int, default=defaults.episodes)
    parser.add_argument("--repeats", type=int, default=defaults.repeats)
    parser.add_argument("--population", type=int, default=defaults.population)
    parser.add_argument("--sampler", default=defaults.sampler)
    parser.add_argument("--videos", type=int, default=defaults.videos)
    parser.add_argument(
        "--max-steps",
        type=int,
        default=defaults.max_steps,
        help="episode horizon of the benchmark (default: 300 for Lift, 3.3x the mean mh demo "
        "length, which keeps the job within 20 minutes; robomimic's is 400; other tasks: "
        "their registered horizon)",
    )
    parser.add_argument("--workers", type=int, default=1, help="vector-env width per process")
    parser.add_argument(
        "--processes",
        type=int,
        default=defaults.processes,
        help="benchmark policy processes side by side (one torch thread each)",
    )
    parser.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    settings = MainJobSettings(
        task=args.task,
        demos=args.demos,
        train_steps=args.train_steps,
        episodes=args.episodes,
        repeats=args.repeats,
        population=args.population,
        sampler=args.sampler,
        videos=args.videos,
        max_steps=args.max_steps,
        processes=args.processes,
    )
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    print(run_main_job(args.out, settings, workers=args.workers))
    return 0
