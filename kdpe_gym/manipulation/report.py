"""The manipulation family's report: the layout of the thesis' Table 8.1.

Rows are methods, columns are task/quality, plus an average column. A cell is the success
rate in percent: mean ± std over the repeats of a stochastic selector and over the column's
checkpoints (training seeds; a single value for one deterministic run) and the 95 % Wilson
interval over all of the cell's episodes. A cell whose episodes all failed with an error shows
the errors, never a success rate. Everything is recomputed from ``records.jsonl``, so
``kdpe-gym report RUN_DIR`` reproduces it exactly.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.contracts.family import method_label, method_order
from kdpe_gym.statistics import (
    compare_to_baseline,
    paired_table_markdown,
    wilson_interval,
)

RECORD_INFO_KEYS: tuple[str, ...] = ()
"""Manipulation records need nothing from ``info`` beyond the guard's success and steps."""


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

    @property
    def all_errors(self) -> bool:
        """Every episode of the cell ended in an error: there is no success rate to show."""
        return self.episodes > 0 and self.errors == self.episodes

    def text(self) -> str:
        if self.all_errors:
            return f"error ({self.errors}/{self.episodes} episodes)"
        lo, hi = self.wilson
        spread = f" ± {self.std:.1f}" if len(self.rates) > 1 else ""
        errors = f" ({self.errors} errors)" if self.errors else ""
        return f"{self.mean:.1f}{spread} [{lo:.0f}, {hi:.0f}]{errors}"


def column_label(record: dict[str, Any]) -> str:
    """A record's table column: task and quality, and the variant when it is not the standard
    scene (records of a standard and a colour-shift run then share one table)."""
    label = f"{record['task']} {record['quality']}"
    variant = record.get("variant", "standard")
    return label if variant == "standard" else f"{label} {variant}"


def build_cells(records: list[dict[str, Any]]) -> tuple[list[str], list[str], dict]:
    """Aggregate records into cells; returns (methods, columns, {(method, column): Cell})."""
    by_key: dict[tuple[str, str], dict[tuple, list[dict]]] = defaultdict(lambda: defaultdict(list))
    columns: list[str] = []
    methods: set[str] = set()
    for r in records:
        column = column_label(r)
        if column not in columns:
            columns.append(column)
        methods.add(r["method"])
        by_key[(r["method"], column)][(r.get("checkpoint", ""), r["repeat"])].append(r)
    ordered = method_order(methods)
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
        means = [
            cells[(method, c)].mean
            for c in columns
            if (method, c) in cells and not cells[(method, c)].all_errors
        ]
        avg = f"{np.mean(means):.1f}" if means else "–"
        lines.append(f"| {method_label(method)} | " + " | ".join(row) + f" | {avg} |")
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
        present = [c for c in columns if (method, c) in cells and not cells[(method, c)].all_errors]
        xs = [x[columns.index(c)] + (i - (len(methods) - 1) / 2) * width for c in present]
        means = [cells[(method, c)].mean for c in present]
        lows = [
            max(0.0, m - cells[(method, c)].wilson[0]) for m, c in zip(means, present, strict=True)
        ]
        highs = [
            max(0.0, cells[(method, c)].wilson[1] - m) for m, c in zip(means, present, strict=True)
        ]
        ax.bar(xs, means, width, yerr=[lows, highs], capsize=3, label=method_label(method))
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


def displacement_table(records: list[dict[str, Any]]) -> str | None:
    """Mean normalised displacement rank of each method's picks per column (0: the member that
    moves least, 1: the one that moves most, 0.5: a uniform pick), or ``None`` when the records
    carry no diagnostic (a run made before it existed)."""
    key = "displacement_rank_normalized_mean"
    values: dict[tuple[str, str], list[float]] = defaultdict(list)
    columns: list[str] = []
    for r in records:
        column = column_label(r)
        if column not in columns:
            columns.append(column)
        if r.get(key) is not None:
            values[(r["method"], column)].append(float(r[key]))
    if not values:
        return None
    lines = ["| Method | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    for method in method_order({m for m, _ in values}):
        row = [
            f"{np.mean(values[(method, c)]):.2f}" if values.get((method, c)) else "–"
            for c in columns
        ]
        lines.append(f"| {method_label(method)} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def paired_markdown(records: list[dict[str, Any]], baseline: str = "dp") -> str | None:
    """Each method against DP over the episodes they share (same env seeds, same noise)."""
    labelled = [dict(r, column=column_label(r)) for r in records if not r.get("error")]
    if not any(r["method"] == baseline for r in labelled):
        return None
    comparisons = [
        dataclasses.replace(c, method=method_label(c.method), baseline=method_label(c.baseline))
        for c in compare_to_baseline(labelled, baseline)
    ]
    return paired_table_markdown(comparisons) if comparisons else None


def report_markdown(records: list[dict[str, Any]]) -> str:
    """The family's section of the report: Table 8.1, the bar plot, the paired comparison
    with DP and the displacement diagnostic."""
    parts = [
        "Success rate (%) — mean ± std over repeats and checkpoints [95 % Wilson interval].",
        markdown_table(records),
        "![success rates](success.png)",
    ]
    paired = paired_markdown(records)
    if paired:
        parts += [
            "Paired with DP on shared episodes (same scene, same noise): success difference, "
            "discordant episodes b (method better) / c (DP better), exact McNemar p-value, "
            "95 % paired bootstrap interval.",
            paired,
        ]
    displacement = displacement_table(records)
    if displacement:
        parts += [
            "Displacement rank of the chosen trajectory within its population (mean over "
            "decisions; 0 = the member that moves least, 0.5 = a uniform pick).",
            displacement,
        ]
    return "\n\n".join(parts)


def report_plots(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """``success.png`` and ``results.csv`` in ``out_dir``."""
    out_dir = Path(out_dir)
    (out_dir / "results.csv").write_text(csv_table(records))
    bar_plot(records, out_dir / "success.png")
    return [out_dir / "success.png", out_dir / "results.csv"]
