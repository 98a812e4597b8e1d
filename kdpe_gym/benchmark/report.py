"""A run's report, rebuilt from its records: one section per env family, then the settings.

Each family's section comes from its report module (its ``family.py``'s ``report_module``).
Around them this module adds what is
common: which cells are incomplete, the settings that produced the numbers, the videos.
Everything is recomputed from ``records.jsonl``, so ``kdpe-gym report RUN_DIR`` reproduces it.
"""

from __future__ import annotations

import platform
from collections import Counter
from pathlib import Path
from typing import Any

from kdpe_gym.benchmark.config import BenchConfig
from kdpe_gym.benchmark.families import family_for_env, family_spec
from kdpe_gym.benchmark.methods import METHODS, import_plugins, method_label
from kdpe_gym.benchmark.store import ResultStore
from kdpe_gym.errors import InputError


def incomplete_cells(config: BenchConfig, records: list[dict[str, Any]]) -> list[str]:
    """Cells holding fewer episodes than the config plans (an interrupted or running run)."""
    done = Counter((r["method"], r["task"], r["quality"]) for r in records)
    planned = Counter()
    for column in config.checkpoints:
        for method in config.methods:
            planned[(method, column.task, column.quality)] += config.episodes * config.repeats_for(
                method
            )
    out = []
    for (method, task, quality), want in planned.items():
        have = done.get((method, task, quality), 0)
        if have < want:
            out.append(f"{task} {quality} {method_label(method)}: {have}/{want} episodes")
    return out


def _stochastic(method: str) -> bool:
    """Whether ``method`` is repeated with different seeds (unknown names: no)."""
    spec = METHODS.get(method)
    return bool(spec and spec.stochastic)


def _column(record: dict[str, Any]) -> str:
    """A record's report column as its family labels it (records written before columns were
    stored lack one)."""
    return family_spec(family_for_env(record["env_id"])).behaviour().column_label(record)


def settings_text(config: BenchConfig, records: list[dict[str, Any]]) -> str:
    """What produced the numbers: the protocol settings and the machine."""
    import torch

    wall = sum(r.get("wall_time", 0.0) for r in records)
    errors = sum(bool(r.get("error")) for r in records)
    horizons = sorted({(r.get("column", ""), r.get("max_steps")) for r in records}, key=str)
    horizon_text = ", ".join(f"{c}: {h or 'task default'}" for c, h in horizons)
    lines = [
        f"- episodes per cell: {config.episodes} (env seeds {config.base_seed}..."
        f"{config.base_seed + config.episodes - 1}, shared by every method)",
        f"- max steps per column: {horizon_text}; device: {config.device}, "
        f"{config.threads} torch threads",
        f"- episodes recorded: {len(records)} ({errors} with errors); "
        f"summed episode wall time {wall / 60:.1f} min",
        f"- machine: {platform.machine()}, {platform.system()}, torch {torch.__version__}",
    ]
    stochastic = [m for m in dict.fromkeys(r["method"] for r in records) if _stochastic(m)]
    if stochastic:
        names = ", ".join(method_label(m) for m in stochastic)
        lines.insert(1, f"- repeats of stochastic methods ({names}): {config.repeats}")
    for family in dict.fromkeys(family_for_env(r["env_id"]) for r in records):
        for line in reversed(family_spec(family).behaviour().settings_lines(config)):
            lines.insert(2, line)
    if config.options:
        lines.insert(2, "- options: " + ", ".join(f"{k}={v}" for k, v in config.options.items()))
    if config.artifacts:
        lines.insert(3, "- artifacts: " + ", ".join(f"{m}={p}" for m, p in config.artifacts))
    return "\n".join(lines)


def write_report(run_dir: str | Path) -> str:
    """Rebuild ``report.md`` and each family's tables and plots in ``run_dir`` from its
    records; returns the Markdown report."""
    store = ResultStore(run_dir)
    config = store.config()
    import_plugins(config.plugins)
    records = [dict(r, column=r.get("column") or _column(r)) for r in store.records()]
    if not records:
        raise InputError(f"{store.path} holds no records yet: run `kdpe-gym bench` first")
    run_dir = Path(run_dir)
    by_family: dict[str, list[dict[str, Any]]] = {}
    for record in records:
        by_family.setdefault(family_for_env(record["env_id"]), []).append(record)
    sections = []
    for family, family_records in by_family.items():
        module = family_spec(family).report()
        module.report_plots(family_records, run_dir)
        title = f"## {family.capitalize()}\n" if len(by_family) > 1 else ""
        sections.append(title + module.report_markdown(family_records))
    videos = sorted({r["video"] for r in records if r.get("video")})
    missing = incomplete_cells(config, records)
    status = (
        "**Incomplete run** — cells with fewer episodes than planned: " + "; ".join(missing)
        if missing
        else "All planned episodes are recorded."
    )
    text = "\n\n".join(
        [
            "# Benchmark results",
            *sections,
            status,
            "## Settings\n" + settings_text(config, records),
            "## Videos\n" + ("\n".join(f"- [{v}]({v})" for v in videos) or "none recorded"),
        ]
    )
    tmp = run_dir / "report.md.partial"
    tmp.write_text(text + "\n")
    tmp.replace(run_dir / "report.md")
    return text
