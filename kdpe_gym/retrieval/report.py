"""The retrieval family's benchmark report: the layout of the thesis' Table 7.2, and breakdowns.

One benchmark episode of ``kdpe_gym/PersonalizedRetrieval-v0`` is one full evaluation of a
method over a split, so an episode record already carries the split's means (``mAP``,
``mRR``, ``R@k``…, :data:`RECORD_INFO_KEYS`). A table cell is the mean over the cell's
episodes (repeats and support draws) ± their standard deviation when there are several —
the thesis' "mean ± std over 5 draws" for k = 1. Rows are methods (in the order they first
appear), columns are the records' ``column`` labels. Errors are shown, never averaged.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.retrieval.metrics import MEAN_METRIC_KEYS

BREAKDOWN_KEYS: tuple[str, ...] = (
    "mAP_single",
    "mAP_multi",
    "mAP_chimeric",
    "mAP_common",
    "mAP_by_kind",
)

RECORD_INFO_KEYS: tuple[str, ...] = (*MEAN_METRIC_KEYS, "queries", *BREAKDOWN_KEYS)
"""Keys of the env's final ``info`` copied into each record (scalars; ``mAP_by_kind`` is a
JSON object serialised as a string, because the kinds depend on the dataset)."""

TABLE_METRICS: tuple[str, ...] = ("mAP", "mRR", "R@1", "R@5", "R@10", "mAP@5", "mAP@10")
"""Columns of the main table per report column (Table 7.2 reports mAP, mRR and R@1)."""


def _ordered(values: list[str]) -> list[str]:
    return list(dict.fromkeys(values))


def _cell(records: list[dict[str, Any]], key: str) -> str:
    good = [r for r in records if r.get("error") is None and _finite(r.get(key))]
    errors = sum(r.get("error") is not None for r in records)
    if not good:
        return f"error ({errors}/{len(records)})" if errors else "—"
    values = np.array([float(r[key]) for r in good]) * 100.0
    text = f"{values.mean():.2f}"
    if len(values) > 1:
        text += f" ± {values.std():.2f}"
    if errors:
        text += f" ({errors} errors)"
    return text


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(float(value))


def _group(records: list[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for record in records:
        groups[(record["method"], record["column"])].append(record)
    return groups


def _kinds(record: dict[str, Any]) -> dict[str, float]:
    raw = record.get("mAP_by_kind")
    if not isinstance(raw, str):
        return {}
    try:
        parsed = json.loads(raw)
    except json.JSONDecodeError:
        return {}
    return {str(k): float(v) for k, v in parsed.items()}


def report_markdown(records: list[dict[str, Any]]) -> str:
    """Table 7.2's layout per column (metrics in %), then the breakdowns of mAP."""
    if not records:
        return "No retrieval records."
    methods = _ordered([r["method"] for r in records])
    columns = _ordered([r["column"] for r in records])
    groups = _group(records)
    lines: list[str] = []
    for column in columns:
        lines.append(f"### {column}")
        lines.append("")
        lines.append("| Method | " + " | ".join(TABLE_METRICS) + " | episodes |")
        lines.append("|---" + "|---:" * (len(TABLE_METRICS) + 1) + "|")
        for method in methods:
            cell = groups.get((method, column))
            if not cell:
                continue
            values = " | ".join(_cell(cell, key) for key in TABLE_METRICS)
            lines.append(f"| {method} | {values} | {len(cell)} |")
        lines.append("")
    lines.append("### mAP breakdowns (%)")
    lines.append("")
    kinds = sorted({kind for r in records for kind in _kinds(r)})
    header = ["single", "multi", "chimeric", "common", *kinds]
    lines.append("| Method | Column | " + " | ".join(header) + " |")
    lines.append("|---|---" + "|---:" * len(header) + "|")
    for column in columns:
        for method in methods:
            cell = groups.get((method, column))
            if not cell:
                continue
            row = [_cell(cell, f"mAP_{name}") for name in ("single", "multi", "chimeric", "common")]
            for kind in kinds:
                values = [
                    _kinds(r)[kind] for r in cell if r.get("error") is None and kind in _kinds(r)
                ]
                row.append(f"{100 * float(np.mean(values)):.2f}" if values else "—")
            lines.append(f"| {method} | {column} | " + " | ".join(row) + " |")
    lines.append("")
    queries = sorted({int(r["queries"]) for r in records if _finite(r.get("queries"))})
    lines.append(
        "- queries per episode: " + (", ".join(map(str, queries)) or "—")
        + "; ties are ranked pessimistically; R@k is a hit rate (any ground truth in the top k)"
    )  # fmt: skip
    return "\n".join(lines)


def report_plots(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """``retrieval_map.png``: mAP per method and column (mean ± std over episodes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not records:
        return []
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    methods = _ordered([r["method"] for r in records])
    columns = _ordered([r["column"] for r in records])
    groups = _group(records)
    width = 0.8 / max(len(methods), 1)
    figure, axis = plt.subplots(figsize=(max(5.0, 1.8 * len(columns) + 2), 3.6))
    for index, method in enumerate(methods):
        means, stds = [], []
        for column in columns:
            values = [
                100 * float(r["mAP"])
                for r in groups.get((method, column), [])
                if r.get("error") is None and _finite(r.get("mAP"))
            ]
            means.append(float(np.mean(values)) if values else 0.0)
            stds.append(float(np.std(values)) if len(values) > 1 else 0.0)
        positions = np.arange(len(columns)) + (index - (len(methods) - 1) / 2) * width
        axis.bar(positions, means, width, yerr=stds, label=method, capsize=3)
    axis.set_xticks(np.arange(len(columns)), columns)
    axis.set_ylabel("mAP (%)")
    axis.set_title("Personalized retrieval")
    axis.legend(fontsize=8)
    figure.tight_layout()
    path = out_dir / "retrieval_map.png"
    temporary = out_dir / "retrieval_map.partial.png"
    figure.savefig(temporary, dpi=120)
    plt.close(figure)
    temporary.replace(path)
    return [path]
