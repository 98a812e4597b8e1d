"""The shape-completion benchmark report: the thesis' Table 6.1 and grasp success, per split.

Records are the benchmark's episode records on ``GraspPartialView`` (one grasp per episode),
carrying the env's final ``info`` keys listed in :data:`RECORD_INFO_KEYS` and the completion
agents' ``episode_stats()`` (``jaccard``, ``chamfer_l1``, ``chamfer_l2``, ``f_score``,
``completion_seconds``, ``planning_seconds``, ``completed_points``). The split of an episode is
its ``split`` key when the env reports it, else its report column.

- **Table 6.1 layout**: mean Jaccard (40³ grid, normalised frame) per method and split, the
  thesis' numbers beside them for reference;
- **grasp success** per method and split, with 95 % Wilson intervals;
- completion quality beyond Jaccard (Chamfer L1, F-score) and time per method;
- plots: grasp success per object family and method (thesis Fig. 6.6), Jaccard per split.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.grasping.completion.sources import SPLITS
from kdpe_gym.statistics import wilson_interval

RECORD_INFO_KEYS: tuple[str, ...] = (
    "is_success",
    "outcome",
    "split",
    "family",
    "model_index",
    "view_index",
    "num_visible",
    "lift_height",
)
"""Keys of the grasp env's final-step ``info`` kept in each record."""

STAT_KEYS = (
    "jaccard",
    "chamfer_l1",
    "chamfer_l2",
    "f_score",
    "completion_seconds",
    "planning_seconds",
)

THESIS_TABLE_6_1: dict[str, tuple[float, float, float]] = {
    "varley": (0.6205, 0.6143, 0.5632),
    "usn": (0.6446, 0.6389, 0.5651),
    "hyper": (0.6712, 0.6667, 0.6023),
}
"""Jaccard reported in the thesis (training views, holdout views, holdout models)."""

METHOD_ORDER = ("oracle", "partial", "varley", "usn", "hyper", "hyper-confidence")
SPLIT_LABELS = {
    "train": "training views",
    "holdout_views": "holdout views",
    "holdout_models": "holdout models",
}


def _label(method: str) -> str:
    from kdpe_gym.contracts.family import method_label

    return method_label(method)


def record_split(record: dict[str, Any]) -> str:
    """The split an episode ran in (``split`` when recorded, else its report column)."""
    return str(record.get("split") or record.get("column") or "all")


def _methods(records: list[dict[str, Any]]) -> list[str]:
    present = {r["method"] for r in records}
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def _splits(records: list[dict[str, Any]]) -> list[str]:
    present = {record_split(r) for r in records}
    return [s for s in SPLITS if s in present] + sorted(present - set(SPLITS))


def _valid(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in records if not r.get("error")]


def _success(record: dict[str, Any]) -> bool:
    return bool(record.get("is_success", record.get("success", False)))


def _finite(values: list[Any]) -> list[float]:
    return [float(v) for v in values if isinstance(v, int | float) and math.isfinite(v)]


def _jaccards(records: list[dict[str, Any]], method: str, split: str) -> list[float]:
    """The finite Jaccard values of ``method``'s episodes in ``split`` (a table cell, a bar)."""
    return _finite(
        [r.get("jaccard") for r in records if r["method"] == method and record_split(r) == split]
    )


def jaccard_table(records: list[dict[str, Any]]) -> str:
    """Table 6.1 layout: mean ± std Jaccard per method (rows) and split (columns)."""
    records, splits = _valid(records), _splits(records)
    header = "| Method | " + " | ".join(SPLIT_LABELS.get(s, s) for s in splits) + " | thesis |"
    lines = [header, "|---|" + "---:|" * len(splits) + "---|"]
    for method in _methods(records):
        cells = []
        for split in splits:
            values = _jaccards(records, method, split)
            cells.append(
                f"{np.mean(values):.4f} ± {np.std(values):.4f} (n={len(values)})" if values else "—"
            )
        if all(c == "—" for c in cells):
            continue
        thesis = THESIS_TABLE_6_1.get(method)
        lines.append(
            f"| {_label(method)} | "
            + " | ".join(cells)
            + f" | {' / '.join(f'{v:.4f}' for v in thesis) if thesis else '—'} |"
        )
    return "\n".join(lines)


def success_table(records: list[dict[str, Any]]) -> str:
    """Grasp success % per method and split with 95 % Wilson intervals and counts."""
    records, splits = _valid(records), _splits(records)
    lines = [
        "| Method | " + " | ".join(SPLIT_LABELS.get(s, s) for s in splits) + " | all |",
        "|---|" + "---:|" * (len(splits) + 1),
    ]
    for method in _methods(records):
        cells = []
        for split in [*splits, None]:
            group = [
                r
                for r in records
                if r["method"] == method and (split is None or record_split(r) == split)
            ]
            wins = sum(_success(r) for r in group)
            if not group:
                cells.append("—")
                continue
            low, high = wilson_interval(wins, len(group))
            cells.append(
                f"{100 * wins / len(group):.1f} [{100 * low:.0f}, {100 * high:.0f}] "
                f"({wins}/{len(group)})"
            )
        lines.append(f"| {_label(method)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def quality_table(records: list[dict[str, Any]]) -> str:
    """Per method: Chamfer L1/L2, F-score@1 %, completion and planning time, outcomes."""
    records = _valid(records)
    lines = [
        "| Method | Chamfer L1 | Chamfer L2 | F-score@1% | completion s (median) "
        "| planning s (median) | outcomes |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for method in _methods(records):
        group = [r for r in records if r["method"] == method]
        stats = {key: _finite([r.get(key) for r in group]) for key in STAT_KEYS}
        outcomes = defaultdict(int)
        for r in group:
            outcomes[str(r.get("outcome", "?"))] += 1

        def mean(key: str, digits: int = 4, stats: dict = stats) -> str:
            return f"{np.mean(stats[key]):.{digits}f}" if stats[key] else "—"

        def median(key: str, stats: dict = stats) -> str:
            return f"{np.median(stats[key]):.3f}" if stats[key] else "—"

        lines.append(
            f"| {_label(method)} | {mean('chamfer_l1')} | {mean('chamfer_l2')} | "
            f"{mean('f_score', 3)} | "
            f"{median('completion_seconds')} | {median('planning_seconds')} | "
            + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
            + " |"
        )
    return "\n".join(lines)


def report_markdown(records: list[dict[str, Any]]) -> str:
    """The family's report section: the three tables and the plots' links."""
    errors = sum(1 for r in records if r.get("error"))
    return "\n\n".join(
        [
            "### Completion quality (Table 6.1 layout: Jaccard on the 40³ grid, normalised frame)",
            jaccard_table(records),
            "### Grasp success (%, 95 % Wilson interval, successes/episodes)",
            success_table(records),
            "### Completion details",
            quality_table(records),
            f"Episodes with errors (excluded above): {errors}.",
            "![grasp success per object family](grasp_success_by_family.png)\n\n"
            "![Jaccard per split](completion_jaccard.png)",
        ]
    )


def report_plots(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """Bar plots: success per object family and method; Jaccard per split and method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    records = _valid(records)
    methods = _methods(records)
    written = []
    families = sorted({str(r.get("family", "all")) for r in records})
    width = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(families) * max(1, len(methods)) / 2), 4))
    for k, method in enumerate(methods):
        rates, lows, highs = [], [], []
        for family in families:
            group = [
                r
                for r in records
                if r["method"] == method and str(r.get("family", "all")) == family
            ]
            wins = sum(_success(r) for r in group)
            rate = wins / len(group) if group else math.nan
            low, high = wilson_interval(wins, len(group)) if group else (math.nan, math.nan)
            rates.append(100 * rate)
            lows.append(100 * (rate - low) if group else 0)
            highs.append(100 * (high - rate) if group else 0)
        x = np.arange(len(families)) + (k - (len(methods) - 1) / 2) * width
        ax.bar(x, rates, width, yerr=[lows, highs], capsize=2, label=_label(method))
    ax.set_xticks(np.arange(len(families)), families, rotation=30, ha="right")
    ax.set_ylabel("grasp success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7)
    ax.set_title("Grasp success per object family (95 % Wilson intervals)")
    fig.tight_layout()
    path = out_dir / "grasp_success_by_family.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)

    splits = _splits(records)
    with_jaccard = [
        m for m in methods if _finite([r.get("jaccard") for r in records if r["method"] == m])
    ]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    width = 0.8 / max(1, len(with_jaccard))
    for k, method in enumerate(with_jaccard):
        means = []
        for split in splits:
            values = _jaccards(records, method, split)
            means.append(np.mean(values) if values else math.nan)
        ax.bar(
            np.arange(len(splits)) + (k - (len(with_jaccard) - 1) / 2) * width,
            means,
            width,
            label=_label(method),
        )
    ax.set_xticks(np.arange(len(splits)), [SPLIT_LABELS.get(s, s) for s in splits])
    ax.set_ylabel("Jaccard (40³)")
    ax.set_ylim(0, 1)
    if with_jaccard:
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out_dir / "completion_jaccard.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(path)
    return written


def write_report(run_dir: Path) -> str:
    """Rebuild ``completion_report.md`` and the plots in ``run_dir`` from its
    ``records.jsonl`` (a ``kdpe-gym bench`` run); returns the Markdown."""
    import json

    from kdpe_gym.errors import MissingInputError

    path = Path(run_dir) / "records.jsonl"
    if not path.is_file():
        raise MissingInputError(
            f"no {path}: run `kdpe-gym bench --tasks GraspPartialView ...` first"
        )
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a torn last line of an interrupted run
    text = report_markdown(records)
    report_plots(records, Path(run_dir))
    tmp = Path(run_dir) / "completion_report.md.tmp"
    tmp.write_text(text + "\n")
    tmp.replace(Path(run_dir) / "completion_report.md")
    return text
