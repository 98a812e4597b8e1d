"""Who runs the episodes: this machine's processes, or an existing Ray cluster.

Both executors hand the same :class:`~kdpe_gym.benchmark.plan.EpisodeSpec` s to the same
:func:`~kdpe_gym.benchmark.runner.run_group`, and every episode's numbers depend on its spec
alone, so the records are identical whichever executor runs them.
"""

from __future__ import annotations

import os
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
) -> int:
    """Run every episode of ``config`` that ``store`` does not hold yet; returns how many ran.

    ``workers`` is the width of the local vector env (worker processes); with
    ``executor="ray"`` the episodes are sharded ``shard_size`` at a time over the cluster at
    ``address`` (``None`` starts or joins a local one).
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of {EXECUTORS}")
    pending, total = pending_episodes(config, store)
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
        if executor == "local":
            set_torch_threads(config.threads)
            for chunk in interleaved_chunks(pending, max(workers, 5)):
                run_group(chunk, config, workers, store.run_dir, sink)
        else:
            _run_on_ray(config, pending, store.run_dir, address, shard_size, sink)
    finally:
        bar.close()
    return len(pending)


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
