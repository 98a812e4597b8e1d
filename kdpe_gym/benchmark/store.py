"""The results store of a run directory: one JSON line per finished episode, append-only.

Each record is written with one ``write`` and flushed to disk before the next episode starts,
so a killed run loses at most the episodes in flight. A torn final line (the process died in
the middle of a write) is dropped when the store is opened again. The run's config is kept
beside the records; resuming with a different config is refused.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from kdpe_gym.benchmark.config import BenchConfig
from kdpe_gym.errors import InputError

RECORDS = "records.jsonl"
CONFIG = "run.json"

TIMING_FIELDS: tuple[str, ...] = (
    "wall_time",  # the runner: the episode's seconds, reset to last step
    "plan_time",  # grasping planner agents: seconds of the plan
    "planning_seconds",  # completion agents: seconds of the plan on the completed cloud
    "completion_seconds",  # completion agents: seconds of the completion model
    "pool_embedding_s",  # retrieval methods: seconds embedding (or fetching) the pool
    "prepare_s",  # retrieval methods: seconds embedding the support and learning tokens
)
"""The record fields that measure time on the machine that ran the episode. They are the only
fields that legitimately differ between two runs of one episode; every other field follows
from the episode's spec and must agree bit for bit."""


def without_timing(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` without its :data:`TIMING_FIELDS`, for comparing runs of the same episodes."""
    return {k: v for k, v in record.items() if k not in TIMING_FIELDS}


class RunDirectoryError(InputError):
    """The run directory cannot be used as asked (exists, different config, corrupt)."""


def record_key(record: dict[str, Any]) -> tuple:
    """The identity of a record: the key of the episode it belongs to."""
    return (
        record["env_id"],
        record["quality"],
        record["checkpoint"],
        record["method"],
        record["repeat"],
        record["episode"],
    )


class ResultStore:
    """Append-only JSONL records in ``run_dir``."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / RECORDS

    @classmethod
    def open(
        cls, run_dir: str | Path, config: BenchConfig, resume: bool = False, overwrite: bool = False
    ) -> ResultStore:
        """Create or reopen the store of ``run_dir`` for ``config``.

        A directory that already holds a run is refused unless ``resume`` (same config
        required) or ``overwrite`` (its records are deleted).
        """
        store = cls(run_dir)
        config_path = store.run_dir / CONFIG
        if config_path.exists() and not (resume or overwrite):
            raise RunDirectoryError(
                f"{store.run_dir} already holds a run; pass --resume to continue it or "
                "--overwrite to start again"
            )
        store.run_dir.mkdir(parents=True, exist_ok=True)
        if config_path.exists() and resume and not overwrite:
            stored = json.loads(config_path.read_text())
            wanted = json.loads(json.dumps(config.to_json()))
            if stored != wanted:
                changed = sorted(
                    k for k in stored.keys() | wanted.keys() if stored.get(k) != wanted.get(k)
                )
                raise RunDirectoryError(
                    f"cannot resume {store.run_dir}: the run was started with different "
                    f"settings ({', '.join(changed)}); use another --out or --overwrite"
                )
            store.drop_torn_tail()
        else:
            store.path.unlink(missing_ok=True)
            config.save(config_path)
        return store

    def drop_torn_tail(self) -> None:
        """Cut a torn final line (the process died mid-write), so appends start on a new line."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            keep = data[: data.rfind(b"\n") + 1]
            with open(self.path, "r+b") as f:
                f.truncate(len(keep))

    def append(self, record: dict[str, Any]) -> None:
        """Add one record durably (one write, flushed and fsynced)."""
        line = json.dumps(record, sort_keys=True, allow_nan=True) + "\n"
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())

    def extend(self, records: Iterable[dict[str, Any]]) -> None:
        """Append several records."""
        for record in records:
            self.append(record)

    def records(self) -> list[dict[str, Any]]:
        """Every complete record, in the order written (a torn last line is ignored)."""
        if not self.path.exists():
            return []
        out = []
        lines = self.path.read_text(encoding="utf-8").split("\n")
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as err:
                if number == len(lines):
                    break
                raise RunDirectoryError(
                    f"{self.path} line {number} is not valid JSON: {err}"
                ) from err
        return out

    def finished_keys(self) -> set[tuple]:
        """Keys of the episodes already recorded."""
        return {record_key(r) for r in self.records()}

    def config(self) -> BenchConfig:
        """The config the run was started with."""
        path = self.run_dir / CONFIG
        if not path.exists():
            raise RunDirectoryError(f"{self.run_dir} holds no benchmark run ({CONFIG} missing)")
        return BenchConfig.from_json(json.loads(path.read_text()))
