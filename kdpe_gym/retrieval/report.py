"""The retrieval family's benchmark report, in the layouts of the thesis' tables.

One benchmark episode of ``kdpe_gym/PersonalizedRetrieval-v0`` is one full evaluation of a
method over a split, so an episode record already carries the split's means (``mAP``,
``mRR``, ``R@k``…), the recognition F1 and the per-query APs (:data:`RECORD_INFO_KEYS`). A
table cell is the mean over the cell's episodes (support draws) ± their standard deviation
when there are several — the thesis' "mean ± std over 5 draws" for k = 1. The report holds:

- **Table 7.2**: mAP, mRR and R@1 per embedder, k and method; the text baselines use no
  support image and are listed once, as k = 0;
- **Table 7.7**: the same rows with mAP@5/10 and R@5/10;
- **Table 7.3**: concept (all, chimeric, common) and context recognition F1 at the largest k;
- the mAP breakdowns per column: single/multi-concept, chimeric/common, seen/held-out context
  (synthetic datasets name the contexts their pre-training never shows) and per kind;
- **paired comparisons** at the largest k: each method against ``image`` and against
  ``text-discriminative``, on the query groups of
  :data:`~kdpe_gym.retrieval.metrics.PAIRED_GROUPS` (fixed before any run): the difference of
  mAP in points with a 95 % paired bootstrap interval over queries (each query's AP averaged
  over the method's support draws first).

Errors are shown, never averaged.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.retrieval.metrics import MEAN_METRIC_KEYS, PAIRED_GROUPS
from kdpe_gym.statistics import paired_bootstrap_interval

BREAKDOWN_KEYS: tuple[str, ...] = (
    "mAP_single",
    "mAP_multi",
    "mAP_chimeric",
    "mAP_common",
    "mAP_seen_context",
    "mAP_held_out_context",
    "mAP_by_kind",
)

F1_KEYS: tuple[str, ...] = (
    "F1_concepts",
    "F1_concepts_chimeric",
    "F1_concepts_common",
    "F1_contexts",
)

RECORD_INFO_KEYS: tuple[str, ...] = (
    *MEAN_METRIC_KEYS,
    "queries",
    *BREAKDOWN_KEYS,
    *F1_KEYS,
    "AP_per_query",
    "query_groups",
)
"""Keys of the env's final ``info`` copied into each record (scalars; ``mAP_by_kind``,
``AP_per_query`` and ``query_groups`` are JSON serialised as strings)."""

TEXT_METHODS: tuple[str, ...] = ("text-coarse", "text-discriminative", "text-rich")
"""Methods that use no support image (k = 0 in the thesis' tables)."""

REFERENCES: tuple[str, ...] = ("image", "text-discriminative")
"""The methods every other one is paired with."""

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


def _shots(record: dict[str, Any]) -> int | None:
    for key, value in record.get("env_kwargs") or ():
        if key == "shots":
            return int(value)
    return None


def _embedder(record: dict[str, Any]) -> str:
    """The record's embedder label: its quality without the shots the sweep appended."""
    quality = str(record.get("quality") or record.get("column", ""))
    shots = _shots(record)
    if shots is not None and quality.endswith(f" {shots}"):
        quality = quality[: -len(f" {shots}")]
    return quality


def _rows(records: list[dict[str, Any]]) -> dict[tuple[str, int, str], list[dict[str, Any]]]:
    """Records by (embedder, k, method), text baselines at k = 0 (their shot columns merged)."""
    rows: dict[tuple[str, int, str], list[dict[str, Any]]] = defaultdict(list)
    seen_text: set[tuple[str, str, int]] = set()
    for record in records:
        method = record["method"]
        if method in TEXT_METHODS:
            # The same text queries in every shot column: keep one record per episode seed.
            key = (_embedder(record), method, int(record.get("env_seed", 0)))
            if key in seen_text:
                continue
            seen_text.add(key)
            rows[(_embedder(record), 0, method)].append(record)
        else:
            rows[(_embedder(record), _shots(record) or 0, method)].append(record)
    return rows


def _table(rows, keys: tuple[str, ...], title: str, caption: str) -> list[str]:
    lines = [f"### {title}", "", caption, ""]
    lines.append("| Embedder | k | Method | " + " | ".join(keys) + " | episodes |")
    lines.append("|---|---:|---" + "|---:" * (len(keys) + 1) + "|")
    for (embedder, shots, method), cell in sorted(rows.items(), key=lambda item: item[0][:2]):
        values = " | ".join(_cell(cell, key) for key in keys)
        lines.append(f"| {embedder} | {shots} | {method} | {values} | {len(cell)} |")
    lines.append("")
    return lines


def _per_query(cell: list[dict[str, Any]]) -> tuple[np.ndarray, dict[str, list[int]]] | None:
    """The cell's per-query AP averaged over its episodes, and its query groups."""
    runs, groups = [], None
    for record in cell:
        if record.get("error") is not None or not isinstance(record.get("AP_per_query"), str):
            continue
        runs.append(np.asarray(json.loads(record["AP_per_query"]), dtype=np.float64))
        if groups is None and isinstance(record.get("query_groups"), str):
            groups = json.loads(record["query_groups"])
    if not runs or groups is None or len({len(r) for r in runs}) != 1:
        return None
    return np.mean(runs, axis=0), groups


def paired_markdown(records: list[dict[str, Any]], resamples: int = 2000) -> list[str]:
    """Each method against :data:`REFERENCES` at the largest k, per query group: mAP
    difference in points and its 95 % paired bootstrap interval over queries."""
    rows = _rows(records)
    lines: list[str] = []
    for embedder in _ordered([key[0] for key in rows]):
        ks = [key[1] for key in rows if key[0] == embedder and key[1] > 0]
        if not ks:
            continue
        top = max(ks)

        def find(method: str, shots: int = top, embedder: str = embedder):
            cell = rows.get((embedder, 0 if method in TEXT_METHODS else shots, method))
            return _per_query(cell) if cell else None

        references = {name: find(name) for name in REFERENCES}
        methods = [m for (e, k, m) in rows if e == embedder and (k == top or k == 0)]
        header = list(PAIRED_GROUPS)
        lines += [f"### Paired differences, {embedder}, k = {top}", ""]
        lines.append(
            "mAP difference in points (method − reference), 95 % paired bootstrap interval over "
            "queries; groups fixed before the run."
        )
        lines.append("")
        lines.append("| Method | vs | " + " | ".join(header) + " |")
        lines.append("|---|---" + "|---:" * len(header) + "|")
        for method in _ordered(methods):
            mine = find(method)
            for name, reference in references.items():
                if method == name or mine is None or reference is None:
                    continue
                ap, groups = mine
                other, _ = reference
                if len(ap) != len(other):
                    continue
                cells = []
                for group in header:
                    members = groups.get(group, [])
                    if not members:
                        cells.append("—")
                        continue
                    difference = 100.0 * (ap[members] - other[members])
                    low, high = paired_bootstrap_interval(difference, resamples=resamples)
                    cells.append(f"{difference.mean():+.2f} [{low:+.2f}, {high:+.2f}]")
                lines.append(f"| {method} | {name} | " + " | ".join(cells) + " |")
        lines.append("")
        counts = references.get("image") or references.get("text-discriminative")
        if counts is not None:
            sizes = ", ".join(f"{g} {len(m)}" for g, m in counts[1].items())
            lines += [f"- queries per group: {sizes}", ""]
    return lines


def report_markdown(records: list[dict[str, Any]]) -> str:
    """Tables 7.2, 7.7 and 7.3 (metrics in %), the mAP breakdowns and the paired comparisons."""
    if not records:
        return "No retrieval records."
    methods = _ordered([r["method"] for r in records])
    columns = _ordered([r["column"] for r in records])
    groups = _group(records)
    rows = _rows(records)
    lines: list[str] = []
    lines += _table(
        rows,
        ("mAP", "mRR", "R@1"),
        "Table 7.2: personalized retrieval",
        "Metrics in %, mean ± std over the episodes' support draws; k = 0: text baselines.",
    )
    lines += _table(
        rows,
        ("mAP", "mAP@5", "mAP@10", "mRR", "R@1", "R@5", "R@10"),
        "Table 7.7: additional metrics",
        "The rows of Table 7.2 with mAP@k and R@k (R@k is a hit rate).",
    )
    largest = max((key[1] for key in rows), default=0)
    f1_rows = {key: cell for key, cell in rows.items() if key[1] in (0, largest)}
    lines += _table(
        f1_rows,
        F1_KEYS,
        "Table 7.3: concept and context recognition (F1, %)",
        "Single-concept queries; the first N retrieved images (N = the ground-truth count), "
        "multi-concept images left out; F1 per concept (context), averaged.",
    )
    lines.append("### mAP breakdowns (%)")
    lines.append("")
    kinds = sorted({kind for r in records for kind in _kinds(r)})
    splits = ("single", "multi", "chimeric", "common", "seen_context", "held_out_context")
    header = ["single", "multi", "chimeric", "common", "seen ctx", "held-out ctx", *kinds]
    lines.append("| Method | Column | " + " | ".join(header) + " |")
    lines.append("|---|---" + "|---:" * len(header) + "|")
    for column in columns:
        for method in methods:
            cell = groups.get((method, column))
            if not cell:
                continue
            row = [_cell(cell, f"mAP_{name}") for name in splits]
            for kind in kinds:
                values = [
                    _kinds(r)[kind] for r in cell if r.get("error") is None and kind in _kinds(r)
                ]
                row.append(f"{100 * float(np.mean(values)):.2f}" if values else "—")
            lines.append(f"| {method} | {column} | " + " | ".join(row) + " |")
    lines.append("")
    lines += paired_markdown(records)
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
