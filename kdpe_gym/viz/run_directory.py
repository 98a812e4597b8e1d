"""Find a benchmark episode in a run directory and turn it into the settings that replay it.

A run directory (``kdpe-gym bench --out DIR``) holds ``run.json`` (the run's settings) and
``records.jsonl`` (one JSON line per episode, with its env seed, selector seed, checkpoint,
method, step count and the chosen index of every decision). Those seeds determine the episode,
so :func:`episode_settings` rebuilds it for :func:`kdpe_gym.viz.rollout.replay_rollout`, and the
replay can be checked against the recorded choices. Both files are read as plain JSON, so the
viewer does not depend on the benchmark's internals.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.selection import Bandwidths
from kdpe_gym.viz.rollout import RolloutSettings

RUN_CONFIG = "run.json"
RECORDS = "records.jsonl"


@dataclass(frozen=True)
class BenchEpisode:
    """One recorded benchmark episode and the settings that replay it."""

    record: dict[str, Any]
    settings: RolloutSettings
    threads: int | None

    @property
    def choices(self) -> list[int] | None:
        """The chosen member of every decision, as recorded (``None`` if not recorded)."""
        choices = self.record.get("choices")
        return None if choices is None else [int(c) for c in choices]


def read_records(run_dir: str | Path) -> list[dict[str, Any]]:
    """Every complete record of ``run_dir`` (a torn last line, from a killed run, is skipped)."""
    path = Path(run_dir) / RECORDS
    if not path.exists():
        raise MissingInputError(
            f"{run_dir} holds no benchmark records ({RECORDS} missing); pass the --out folder "
            "of a `kdpe-gym bench` run"
        )
    records = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def _resolve_checkpoint(path: str, run_dir: Path) -> str:
    """The checkpoint as recorded, or found relative to the run directory or its parents (a run
    started with relative paths from another working directory)."""
    candidate = Path(path)
    if candidate.is_absolute() or candidate.exists():
        return str(candidate)
    for base in [run_dir, *run_dir.resolve().parents]:
        if (base / candidate).exists():
            return str(base / candidate)
    raise MissingInputError(
        f"the episode's checkpoint {path!r} is not found from here, from {run_dir} or its "
        "parents; run from the directory the benchmark was started in"
    )


def find_record(
    records: list[dict[str, Any]],
    episode: int,
    method: str | None = None,
    quality: str | None = None,
    task: str | None = None,
    repeat: int = 0,
) -> dict[str, Any]:
    """The one record of ``episode`` matching the filters; an ambiguous or empty match raises
    with the values that would disambiguate it."""
    matches = [
        r
        for r in records
        if int(r.get("episode", -1)) == episode
        and int(r.get("repeat", 0)) == repeat
        and (method is None or r.get("method") == method)
        and (quality is None or r.get("quality") == quality)
        and (task is None or r.get("task") == task)
    ]
    if len(matches) == 1:
        return matches[0]
    if not matches:
        episodes = sorted({int(r.get("episode", -1)) for r in records})
        methods = sorted({str(r.get("method")) for r in records})
        raise InputError(
            f"no record of episode {episode} (method {method}, quality {quality}, task {task}, "
            f"repeat {repeat}); the run has episodes {episodes[:5]}…{episodes[-1:]} and methods "
            f"{methods}"
            if episodes
            else "the run has no records yet"
        )
    options = sorted(
        {(str(r.get("task")), str(r.get("quality")), str(r.get("method"))) for r in matches}
    )
    raise InputError(
        f"episode {episode} matches {len(matches)} records {options}; narrow it down with "
        "--method, --quality or --task"
    )


def episode_settings(
    run_dir: str | Path,
    episode: int,
    method: str | None = None,
    quality: str | None = None,
    task: str | None = None,
    repeat: int = 0,
) -> BenchEpisode:
    """The settings that replay one recorded episode of ``run_dir``.

    The replay's horizon is the episode's recorded step count: it ends where the original did
    (by success, time limit or error) whatever horizon rule the run used.
    """
    run_dir = Path(run_dir)
    config_path = run_dir / RUN_CONFIG
    if not config_path.exists():
        raise MissingInputError(f"{run_dir} holds no benchmark run ({RUN_CONFIG} missing)")
    config = json.loads(config_path.read_text())
    record = find_record(read_records(run_dir), episode, method, quality, task, repeat)
    if record.get("error"):
        raise InputError(
            f"episode {episode} ended with an error and cannot be replayed: {record['error']}"
        )
    scheduler, _, steps = str(config.get("sampler", "ddim:10")).partition(":")
    env_kwargs = dict(config.get("env_kwargs") or {})
    env_kwargs.update({str(k): v for k, v in (record.get("env_kwargs") or [])})
    checkpoint = record.get("checkpoint") or record.get("artifact")
    if not checkpoint:
        raise InputError(f"the record of episode {episode} names no policy checkpoint")
    settings = RolloutSettings(
        checkpoint=_resolve_checkpoint(str(checkpoint), run_dir),
        env_id=str(record["env_id"]),
        env_seed=int(record["env_seed"]),
        method=str(record["method"]),
        population=int(config.get("population", 100)),
        scheduler=scheduler.upper(),
        steps=int(steps or 10),
        max_steps=int(record["steps"]) if record.get("steps") else config.get("max_steps"),
        obs_mode=str(config.get("obs_mode", "low_dim")),
        selection_seed=int(record.get("selector_seed", 0)),
        bandwidths=Bandwidths(),
        device=str(config.get("device", "cpu")),
        env_kwargs=env_kwargs,
    )
    threads = config.get("threads")
    return BenchEpisode(
        record=record, settings=settings, threads=None if threads is None else int(threads)
    )
