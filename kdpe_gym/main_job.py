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
import os
import queue
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kdpe_gym.manipulation.envs.robosuite_logging import quiet_robosuite_logger

QUALITIES = ("ph", "mh")


@dataclass(frozen=True)
class MainJobSettings:
    """Sizes of the main job (defaults fit about 20 minutes on a 2-core CPU)."""

    task: str = "Lift"
    demos: int = 100
    train_steps: int = 3000
    episodes: int = 12
    repeats: int = 1
    """Runs of the stochastic DP baseline per scene. One keeps the comparison with every other
    method an exact McNemar pairing and the job in its budget (3 repeats were a third of the
    benchmark's time); the spread that matters here is over training seeds (``train_seeds``)."""
    population: int = 16
    sampler: str = "ddim:10"
    max_steps: int | None = None
    """Benchmark horizon; ``None``: :func:`default_max_steps`."""
    videos: int = 1
    seed: int = 0
    processes: int = 2
    """Benchmark policy processes side by side, one torch thread each (the 2 cores)."""
    train_seeds: tuple[int, ...] = ()
    """Training seeds per dataset (several: one checkpoint each, one column, its spread in the
    report); empty: the preset's seed, one checkpoint."""
    mh_horizon: bool = True
    """Evaluate the mh policy at the thesis' mh horizon (Lift: 500) when ``max_steps`` is not
    given; the ph policy keeps the task's ``quick_horizon``."""

    def horizon(self, quality: str) -> int:
        """The benchmark horizon of the ``quality`` policy: ``max_steps``, else the thesis' mh
        horizon for mh (with ``mh_horizon``), else :func:`default_max_steps`."""
        from kdpe_gym.registry import task_spec

        if self.max_steps is not None:
            return self.max_steps
        if quality == "mh" and self.mh_horizon:
            return task_spec(self.task).eval_horizon("mh")
        return default_max_steps(self.task)


def default_max_steps(task: str) -> int:
    """The benchmark horizon the main job uses for ``task`` unless told otherwise: the
    registry row's ``quick_horizon`` (Lift: 300, 3.3x the mean length of the scripted mh demos,
    which keeps the job inside its CPU budget), else its registered (robomimic) horizon."""
    from kdpe_gym.registry import task_spec

    spec = task_spec(task)
    return spec.quick_horizon or spec.horizon


@dataclass(frozen=True)
class StageJob:
    """One job of a parallel stage: a typed call run in its own process.

    ``target`` is a module-level function called as ``target(**kwargs, on_progress=callback)``;
    the callback takes ``(done, total)`` and drives the job's progress bar in the parent.
    Everything the job prints goes to ``log``.
    """

    name: str
    target: Callable[..., object]
    kwargs: dict[str, Any]
    total: int
    log: Path


def _job_process(job: StageJob, key: int, updates: Any) -> None:
    """Body of a stage process: one torch thread, output to the job's log, progress to the
    parent; a failure is sent as its traceback."""
    import torch

    torch.set_num_threads(1)
    job.log.parent.mkdir(parents=True, exist_ok=True)
    with open(job.log, "a") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        sys.stdout = sys.stderr = log
        quiet_robosuite_logger()
        try:
            job.target(**job.kwargs, on_progress=lambda done, total: updates.put((key, done)))
        except BaseException:
            updates.put((key, "error:" + traceback.format_exc()))
            raise
        finally:
            log.flush()
    updates.put((key, "done"))


def run_parallel(jobs: list[StageJob], progress: bool = True) -> None:
    """Run ``jobs`` side by side (one process and one torch thread each, the machine's two
    cores), with one progress bar per job; raise naming every job that failed and its log."""
    import multiprocessing

    from tqdm.auto import tqdm

    if not jobs:
        return
    context = multiprocessing.get_context("spawn")
    updates = context.Queue()
    threads = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    previous = {k: os.environ.get(k) for k in threads}
    os.environ.update(threads)  # inherited by the spawned processes only
    try:
        procs = [
            context.Process(target=_job_process, args=(job, i, updates), name=job.name)
            for i, job in enumerate(jobs)
        ]
        for proc in procs:
            proc.start()
    finally:
        for key, value in previous.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    bars = [
        tqdm(total=job.total, desc=job.name, position=i, leave=True, disable=not progress)
        for i, job in enumerate(jobs)
    ]
    failed: dict[int, str] = {}
    finished: set[int] = set()
    try:
        while len(finished) < len(jobs):
            try:
                key, value = updates.get(timeout=1.0)
            except queue.Empty:
                for i, proc in enumerate(procs):
                    if i not in finished and proc.exitcode is not None:
                        finished.add(i)
                        if proc.exitcode != 0 and i not in failed:
                            failed[i] = f"exit code {proc.exitcode}"
                continue
            if value == "done":
                finished.add(key)
            elif isinstance(value, str) and value.startswith("error:"):
                failed[key] = value.strip().splitlines()[-1]
            else:
                bars[key].n = int(value)
                bars[key].refresh()
        for proc in procs:
            proc.join()
    finally:
        for bar in bars:
            bar.close()
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
                proc.join()
    if failed:
        raise RuntimeError(
            "; ".join(
                f"{jobs[i].name} failed ({why}; log: {jobs[i].log})" for i, why in failed.items()
            )
        )


def collect_job(
    task: str, profile: str, episodes: int, seed: int, out: str, resume: bool, on_progress
) -> None:
    """A main-job collection: ``kdpe-gym collect`` with these arguments."""
    from kdpe_gym.manipulation.datasets.collect import CollectionConfig, collect

    config = CollectionConfig(task=task, profile=profile, episodes=episodes, seed=seed)
    collect(config, out, resume=resume, progress=False, on_progress=on_progress)


def train_job(
    dataset: str, out: str, steps: int, resume: bool, seed: int | None, on_progress
) -> None:
    """A main-job training: ``kdpe-gym train --preset cpu-small`` with these arguments."""
    from kdpe_gym.manipulation.training.presets import get_preset
    from kdpe_gym.manipulation.training.trainer import train

    preset = get_preset("cpu-small").with_overrides(steps=steps, seed=seed)
    train(
        dataset,
        out,
        preset,
        resume=resume,
        progress=False,
        on_step=lambda step, loss: on_progress(step, steps),
    )


def run_main_job(
    out: Path, settings: MainJobSettings, workers: int = 1, progress: bool = True
) -> str:
    """Run (or resume) every stage into ``out`` and return the Markdown report."""
    from kdpe_gym.benchmark.commands import run_bench
    from kdpe_gym.benchmark.config import PRESETS, BenchConfig, CheckpointSpec, SamplerSpec
    from kdpe_gym.manipulation.datasets.lerobot_io import is_complete

    out.mkdir(parents=True, exist_ok=True)
    task = settings.task
    timings: dict[str, float] = {}

    start = time.perf_counter()
    jobs = []
    for quality in QUALITIES:
        data = out / "data" / f"{task.lower()}_{quality}"
        if data.exists() and is_complete(data):
            continue
        kwargs = dict(
            task=task,
            profile=quality,
            episodes=settings.demos,
            seed=settings.seed,
            out=str(data),
            resume=data.exists(),
        )
        log = out / "logs" / f"collect_{quality}.log"
        jobs.append(StageJob(f"collect {quality}", collect_job, kwargs, settings.demos, log))
    print(f"[1/3] collecting {len(jobs)} dataset(s) of {settings.demos} {task} demos", flush=True)
    run_parallel(jobs, progress)
    timings["collect"] = time.perf_counter() - start

    start = time.perf_counter()
    jobs = []
    columns = []
    for quality in QUALITIES:
        data = out / "data" / f"{task.lower()}_{quality}"
        for seed in settings.train_seeds or (None,):
            name = f"{task.lower()}_{quality}" + ("" if seed is None else f"_seed{seed}")
            ckpt = out / "checkpoints" / name
            columns.append(
                CheckpointSpec(
                    task=task,
                    quality=quality,
                    path=str(ckpt),
                    env_kwargs=(("max_episode_steps", settings.horizon(quality)),),
                )
            )
            if (ckpt / "config.json").exists() and _finished(ckpt, settings.train_steps):
                continue
            kwargs = dict(
                dataset=str(data),
                out=str(ckpt),
                steps=settings.train_steps,
                resume=ckpt.exists(),
                seed=seed,
            )
            log = out / "logs" / f"train_{name[len(task) + 1 :]}.log"
            jobs.append(StageJob(f"train {name}", train_job, kwargs, settings.train_steps, log))
    print(
        f"[2/3] training {len(jobs)} cpu-small policy(ies), {settings.train_steps} steps",
        flush=True,
    )
    run_parallel(jobs, progress)
    timings["train"] = time.perf_counter() - start

    start = time.perf_counter()
    print("[3/3] benchmarking dp, kdpe, tr-kdpe, kdpe-ood", flush=True)
    quick = dict(PRESETS["quick"])
    quick.update(
        episodes=settings.episodes,
        repeats=settings.repeats,
        population=settings.population,
        sampler=SamplerSpec.parse(settings.sampler),
        videos=settings.videos,
        threads=1,
    )
    config = BenchConfig(tasks=(task,), checkpoints=tuple(columns), **quick)
    bench_dir = out / "bench"
    report = run_bench(
        config,
        bench_dir,
        resume=(bench_dir / "run.json").exists(),
        workers=workers,
        processes=settings.processes,
        progress=progress,
    )
    timings["bench"] = time.perf_counter() - start
    summary = ", ".join(f"{k} {v / 60:.1f} min" for k, v in timings.items())
    report += f"\n\nMain job stage times (this run): {summary}\n"
    (bench_dir / "report.md").write_text(report)
    return report


def _finished(ckpt: Path, steps: int) -> bool:
    import json

    from kdpe_gym.manipulation.training.trainer import RUN_FILE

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
    parser.add_argument(
        "--train-seeds",
        help="comma-separated training seeds: one policy per seed and dataset, sharing the "
        "dataset's report column (its spread over seeds is reported); default: one policy",
    )
    parser.add_argument(
        "--mh-horizon",
        action=argparse.BooleanOptionalAction,
        default=defaults.mh_horizon,
        help="evaluate the mh policy at the thesis' mh horizon (Lift: 500) instead of the "
        "ph policy's",
    )
    parser.add_argument("--workers", type=int, default=1, help="vector-env width per process")
    parser.add_argument(
        "--processes",
        type=int,
        default=defaults.processes,
        help="benchmark policy processes side by side (one torch thread each)",
    )
    parser.set_defaults(func=_main)


def _seeds(text: str | None) -> tuple[int, ...]:
    from kdpe_gym.errors import InputError

    items = [t.strip() for t in (text or "").split(",") if t.strip()]
    if not all(t.isdigit() for t in items):
        raise InputError(f"--train-seeds takes comma-separated integers, got {text!r}")
    return tuple(int(t) for t in items)


def _main(args: argparse.Namespace) -> int:
    import dataclasses

    values = {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(MainJobSettings)
        if hasattr(args, f.name)
    }
    settings = MainJobSettings(**{**values, "train_seeds": _seeds(args.train_seeds)})
    quiet_robosuite_logger()
    print(run_main_job(args.out, settings, workers=args.workers))
    return 0
