"""Tables and plots from a run's stored records, in the layout of the thesis' Table 8.1.

Rows are methods, columns are task/quality, plus an average column. A cell is the success
rate in percent: mean ± std over the repeats of a stochastic selector (a single value for
deterministic ones) and the 95 % Wilson interval over all of the cell's episodes. Everything
is recomputed from ``records.jsonl``, so ``kdpe-gym report RUN_DIR`` reproduces it exactly.
"""

from __future__ import annotations

import csv
import io
import math
import platform
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.benchmark.config import BenchConfig
from kdpe_gym.benchmark.store import ResultStore

METHOD_ORDER = ("dp", "kdpe", "tr-kdpe", "kdpe-ood")
METHOD_LABELS = {"dp": "DP", "kdpe": "KDPE", "tr-kdpe": "Tr-KDPE", "kdpe-ood": "KDPE-OOD"}


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion, as fractions in [0, 1]."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, center - half), min(1.0, center + half))


@dataclass(frozen=True)
class Cell:
    """One (method, column) entry of the table."""

    method: str
    column: str
    rates: tuple[float, ...]  # success % of each repeat
    episodes: int
    successes: int
    errors: int

    @property
    def mean(self) -> float:
        return float(np.mean(self.rates))

    @property
    def std(self) -> float:
        return float(np.std(self.rates)) if len(self.rates) > 1 else 0.0

    @property
    def wilson(self) -> tuple[float, float]:
        lo, hi = wilson_interval(self.successes, self.episodes)
        return (100 * lo, 100 * hi)

    def text(self) -> str:
        lo, hi = self.wilson
        spread = f" ± {self.std:.1f}" if len(self.rates) > 1 else ""
        return f"{self.mean:.1f}{spread} [{lo:.0f}, {hi:.0f}]"


def column_label(record: dict[str, Any]) -> str:
    """A record's table column: task and quality, and the variant when it is not the standard
    scene (records of a standard and a colour-shift run then share one table)."""
    label = f"{record['task']} {record['quality']}"
    variant = record.get("variant", "standard")
    return label if variant == "standard" else f"{label} {variant}"


def build_cells(records: list[dict[str, Any]]) -> tuple[list[str], list[str], dict]:
    """Aggregate records into cells; returns (methods, columns, {(method, column): Cell})."""
    by_key: dict[tuple[str, str], dict[int, list[dict]]] = defaultdict(lambda: defaultdict(list))
    columns: list[str] = []
    methods: set[str] = set()
    for r in records:
        column = column_label(r)
        if column not in columns:
            columns.append(column)
        methods.add(r["method"])
        by_key[(r["method"], column)][r["repeat"]].append(r)
    ordered = [m for m in METHOD_ORDER if m in methods] + sorted(methods - set(METHOD_ORDER))
    cells = {}
    for (method, column), repeats in by_key.items():
        rates = tuple(
            100 * np.mean([r["success"] for r in eps]) for _, eps in sorted(repeats.items())
        )
        flat = [r for eps in repeats.values() for r in eps]
        cells[(method, column)] = Cell(
            method=method,
            column=column,
            rates=rates,
            episodes=len(flat),
            successes=sum(bool(r["success"]) for r in flat),
            errors=sum(bool(r.get("error")) for r in flat),
        )
    return ordered, columns, cells


def markdown_table(records: list[dict[str, Any]]) -> str:
    """The success table as Markdown (rows methods, columns task/quality, average)."""
    methods, columns, cells = build_cells(records)
    lines = [
        "| Method | " + " | ".join(columns) + " | Avg |",
        "|---|" + "---:|" * (len(columns) + 1),
    ]
    for method in methods:
        row = [cells[(method, c)].text() if (method, c) in cells else "–" for c in columns]
        means = [cells[(method, c)].mean for c in columns if (method, c) in cells]
        avg = f"{np.mean(means):.1f}" if means else "–"
        lines.append(f"| {METHOD_LABELS.get(method, method)} | " + " | ".join(row) + f" | {avg} |")
    return "\n".join(lines)


def csv_table(records: list[dict[str, Any]]) -> str:
    """One CSV row per cell, with every number the Markdown table summarises."""
    methods, columns, cells = build_cells(records)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(
        [
            "method",
            "column",
            "mean",
            "std",
            "repeats",
            "episodes",
            "successes",
            "wilson_lo",
            "wilson_hi",
            "errors",
        ]
    )
    for method in methods:
        for column in columns:
            cell = cells.get((method, column))
            if cell is None:
                continue
            lo, hi = cell.wilson
            writer.writerow(
                [
                    method,
                    column,
                    f"{cell.mean:.2f}",
                    f"{cell.std:.2f}",
                    len(cell.rates),
                    cell.episodes,
                    cell.successes,
                    f"{lo:.2f}",
                    f"{hi:.2f}",
                    cell.errors,
                ]
            )
    return out.getvalue()


def bar_plot(records: list[dict[str, Any]], path: Path) -> None:
    """Grouped bars of success % per column and method, Wilson intervals as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods, columns, cells = build_cells(records)
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(max(4.0, 1.8 * len(columns) + 1.5), 3.6))
    x = np.arange(len(columns))
    for i, method in enumerate(methods):
        present = [c for c in columns if (method, c) in cells]
        xs = [x[columns.index(c)] + (i - (len(methods) - 1) / 2) * width for c in present]
        means = [cells[(method, c)].mean for c in present]
        lows = [m - cells[(method, c)].wilson[0] for m, c in zip(means, present, strict=True)]
        highs = [cells[(method, c)].wilson[1] - m for m, c in zip(means, present, strict=True)]
        ax.bar(
            xs, means, width, yerr=[lows, highs], capsize=3, label=METHOD_LABELS.get(method, method)
        )
    ax.set_xticks(x, columns)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    ax.legend(
        fontsize=8,
        ncols=min(4, len(methods)),
        loc="upper center",
        bbox_to_anchor=(0.5, -0.12),
        frameon=False,
    )
    ax.set_title("Success rate, 95 % Wilson intervals")
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".partial.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


def incomplete_cells(config: BenchConfig, records: list[dict[str, Any]]) -> list[str]:
    """Cells holding fewer episodes than the config plans (an interrupted or running run)."""
    _, _, cells = build_cells(records)
    out = []
    for ckpt in config.checkpoints:
        for method in config.methods:
            planned = config.episodes * config.repeats_for(method)
            cell = cells.get((method, ckpt.column))
            done = cell.episodes if cell else 0
            if done < planned:
                label = METHOD_LABELS.get(method, method)
                out.append(f"{ckpt.column} {label}: {done}/{planned} episodes")
    return out


def settings_text(config: BenchConfig, records: list[dict[str, Any]]) -> str:
    """What produced the numbers: the protocol settings and the machine."""
    import torch

    wall = sum(r.get("wall_time", 0.0) for r in records)
    errors = sum(bool(r.get("error")) for r in records)
    return "\n".join(
        [
            f"- episodes per cell: {config.episodes} (env seeds {config.base_seed}..."
            f"{config.base_seed + config.episodes - 1}, shared by every method)",
            f"- repeats of stochastic selectors (DP): {config.repeats}",
            f"- population N: {config.population}; sampler: {config.sampler}; "
            f"observations: {config.obs_mode}; variant: {config.variant}",
            f"- max steps: {config.max_steps or 'task default'}; device: {config.device}, "
            f"{config.threads} torch threads",
            f"- episodes recorded: {len(records)} ({errors} with errors); "
            f"summed episode wall time {wall / 60:.1f} min",
            f"- machine: {platform.machine()}, {platform.system()}, torch {torch.__version__}",
        ]
    )


def write_report(run_dir: str | Path) -> str:
    """Rebuild ``report.md``, ``results.csv`` and ``success.png`` in ``run_dir`` from its
    records; returns the Markdown report."""
    store = ResultStore(run_dir)
    config = store.config()
    records = store.records()
    if not records:
        raise ValueError(f"{store.path} holds no records yet: run `kdpe-gym bench` first")
    run_dir = Path(run_dir)
    (run_dir / "results.csv").write_text(csv_table(records))
    bar_plot(records, run_dir / "success.png")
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
            "Success rate (%) — mean ± std over repeats [95 % Wilson interval].",
            markdown_table(records),
            status,
            "## Settings\n" + settings_text(config, records),
            "![success rates](success.png)",
            "## Videos\n" + ("\n".join(f"- [{v}]({v})" for v in videos) or "none recorded"),
        ]
    )
    tmp = run_dir / "report.md.partial"
    tmp.write_text(text + "\n")
    tmp.replace(run_dir / "report.md")
    return text
