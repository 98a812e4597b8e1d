"""Who runs the episodes: this machine's processes, or an existing Ray cluster.

Both executors hand the same :class:`~kdpe_gym.benchmark.plan.EpisodeSpec` s to the same
:func:`~kdpe_gym.benchmark.runner.run_group`, and every episode's numbers depend on its spec
alone, so the records are identical whichever executor runs them.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import traceback
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from kdpe_gym.benchmark.config import BenchConfig
from kdpe_gym.benchmark.plan import EpisodeSpec, plan_episodes
from kdpe_gym.benchmark.runner import group_specs, run_group, set_torch_threads
from kdpe_gym.benchmark.store import ResultStore

EXECUTORS = ("local", "ray")


def pending_episodes(config: BenchConfig, store: ResultStore) -> tuple[list[EpisodeSpec], int]:
    """The planned episodes not yet in the store, and how many are planned in all."""
    specs = plan_episodes(config)
    done = store.finished_keys()
    return [s for s in specs if s.key not in done], len(specs)


def run_benchmark(
    config: BenchConfig,
    store: ResultStore,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    shard_size: int = 4,
    progress: bool = True,
    processes: int = 1,
) -> int:
    """Run every episode of ``config`` that ``store`` does not hold yet; returns how many ran.

    ``workers`` is the width of the local vector env (worker processes); ``processes`` > 1
    runs that many local policy processes side by side (each with ``config.threads`` torch
    threads and its own vector env), streaming every record back as its episode ends; with
    ``executor="ray"`` the episodes are sharded ``shard_size`` at a time over the cluster at
    ``address`` (``None`` starts or joins a local one).
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of {EXECUTORS}")
    if processes < 1:
        raise ValueError(f"processes must be at least 1, got {processes}")
    pending, total = pending_episodes(config, store)
    if pending:
        check_columns(config)
    bar = tqdm(
        total=total,
        initial=total - len(pending),
        unit="episode",
        desc="bench",
        disable=not progress,
    )
    successes = {"n": 0, "ok": 0}

    def sink(record: dict[str, Any]) -> None:
        store.append(record)
        successes["n"] += 1
        successes["ok"] += int(record["success"])
        bar.set_postfix_str(
            f"{record['method']} {record['task']} ok {successes['ok']}/{successes['n']}"
        )
        bar.update(1)

    try:
        if executor == "local" and processes > 1:
            chunks = interleaved_chunks(pending, max(workers, 5))
            _run_in_processes(config, chunks, store.run_dir, workers, processes, sink)
        elif executor == "local":
            set_torch_threads(config.threads)
            for chunk in interleaved_chunks(pending, max(workers, 5)):
                run_group(chunk, config, workers, store.run_dir, sink)
        else:
            _run_on_ray(config, pending, store.run_dir, address, shard_size, sink)
    finally:
        bar.close()
    return len(pending)


def check_columns(config: BenchConfig) -> None:
    """Refuse, before the first episode, what would make every episode of a column fail: a
    checkpoint or artifact that does not exist, or a policy whose observation keys or action
    layout do not fit its column's env (an agent with ``check_env``)."""
    import gymnasium as gym

    from kdpe_gym.benchmark.methods import method_spec
    from kdpe_gym.benchmark.plan import plan_episodes
    from kdpe_gym.benchmark.runner import build_agents, env_kwargs
    from kdpe_gym.errors import InputError

    config.check_paths()
    checked: set[str] = set()
    for spec in plan_episodes(config):
        if method_spec(spec.method).artifact != "column" or spec.checkpoint in checked:
            continue
        checked.add(spec.checkpoint)
        kwargs = {k: v for k, v in env_kwargs(config, spec).items() if k != "render_mode"}
        env = gym.make(spec.env_id, **kwargs)
        try:
            agent = build_agents(spec, config, [None])[0]
            check = getattr(agent, "check_env", None)
            if check is not None:
                try:
                    check(env)
                except ValueError as err:
                    raise InputError(
                        f"checkpoint {spec.checkpoint} does not fit {spec.env_id}: {err}"
                    ) from None
        finally:
            env.close()


def interleaved_chunks(pending: list[EpisodeSpec], size: int) -> list[list[EpisodeSpec]]:
    """Chunks of ``size`` episodes of one policy each, taken round-robin over the methods and
    repeats of a checkpoint, so an interrupted run leaves every cell with a similar number of
    episodes. Episodes are independent of their neighbours, so the order changes no record."""
    per_checkpoint: dict[tuple[str, str], list[list[list[EpisodeSpec]]]] = {}
    for group in group_specs(pending):
        chunks = [group[i : i + size] for i in range(0, len(group), max(1, size))]
        per_checkpoint.setdefault((group[0].env_id, group[0].checkpoint), []).append(chunks)
    order: list[list[EpisodeSpec]] = []
    for lists in per_checkpoint.values():
        for round_ in range(max(len(chunks) for chunks in lists)):
            order += [chunks[round_] for chunks in lists if round_ < len(chunks)]
    return order


def _process_worker(
    config_json: dict, run_dir: str, workers: int, tasks: Any, results: Any
) -> None:
    """One local policy process: run chunks from ``tasks`` until a ``None``, sending each
    record to ``results`` as its episode ends."""
    config = BenchConfig.from_json(config_json)
    set_torch_threads(config.threads)
    try:
        while (chunk := tasks.get()) is not None:
            specs = [EpisodeSpec(**s) for s in chunk]
            run_group(specs, config, workers, Path(run_dir), lambda r: results.put(("record", r)))
    except BaseException:
        results.put(("error", traceback.format_exc()))
        raise
    results.put(("done", None))


def _run_in_processes(
    config: BenchConfig,
    chunks: list[list[EpisodeSpec]],
    run_dir: Path,
    workers: int,
    processes: int,
    sink,
) -> None:
    """Run ``chunks`` over ``processes`` spawned processes; the parent alone writes the store,
    so a record is durable as soon as its episode ends in any process."""
    context = multiprocessing.get_context("spawn")
    tasks, results = context.Queue(), context.Queue()
    for chunk in chunks:
        tasks.put([s.to_dict() for s in chunk])
    count = max(1, min(processes, len(chunks)))
    for _ in range(count):
        tasks.put(None)
    procs = [
        context.Process(
            target=_process_worker,
            args=(config.to_json(), str(run_dir), workers, tasks, results),
            name=f"kdpe-bench-{i}",
        )
        for i in range(count)
    ]
    for proc in procs:
        proc.start()
    try:
        done = 0
        while done < count:
            try:
                kind, payload = results.get(timeout=2.0)
            except queue.Empty:
                dead = [p for p in procs if p.exitcode not in (None, 0)]
                if dead:
                    raise RuntimeError(
                        f"benchmark process {dead[0].name} died with exit code "
                        f"{dead[0].exitcode}; finished episodes are stored, run again to resume"
                    ) from None
                continue
            if kind == "record":
                sink(payload)
            elif kind == "done":
                done += 1
            else:
                raise RuntimeError(f"a benchmark process failed:\n{payload}")
        for proc in procs:
            proc.join()
    finally:
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
                proc.join()


def _shards(pending: list[EpisodeSpec], size: int) -> list[list[EpisodeSpec]]:
    out = []
    for group in group_specs(pending):
        out += [group[i : i + size] for i in range(0, len(group), max(1, size))]
    return out


def _ray_shard(config_json: dict, specs: list[dict], run_dir: str) -> list[dict[str, Any]]:
    """One Ray task: run a shard with the local runner (one slot) and return its records."""
    config = BenchConfig.from_json(config_json)
    set_torch_threads(config.threads)
    records: list[dict[str, Any]] = []
    run_group([EpisodeSpec(**s) for s in specs], config, 1, Path(run_dir), records.append)
    return records


def _run_on_ray(config, pending, run_dir: Path, address, shard_size: int, sink) -> None:
    try:
        import ray
    except ImportError as err:
        raise RuntimeError(
            "the ray executor needs Ray: pip install 'kdpe-gym[ray]' (or pip install ray)"
        ) from err
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    env_vars = {k: os.environ[k] for k in ("MUJOCO_GL", "HF_HUB_OFFLINE") if k in os.environ}
    task = ray.remote(num_cpus=1, runtime_env={"env_vars": env_vars})(_ray_shard)
    futures = [
        task.remote(config.to_json(), [s.to_dict() for s in shard], str(run_dir))
        for shard in _shards(pending, shard_size)
    ]
    while futures:
        ready, futures = ray.wait(futures, num_returns=1)
        for records in ray.get(ready):
            for record in records:
                sink(record)
