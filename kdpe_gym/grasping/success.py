"""Grasp success tables: success per split and per object family with Wilson
intervals, the outcome breakdown, and a bar plot — from plain episode record dicts.

A record is one episode (one grasp). The keys used: ``method``; ``success`` (bool; else
``is_success``, else ``outcome == "success"``); ``error`` (an episode that crashed counts as a
failure and is listed); and the env's final-``info`` keys :data:`RECORD_INFO_KEYS` (``split``,
``family``, ``outcome``, ``lift_height``, ``num_visible``, …). When a record has no ``split``,
its ``column`` (or ``env_id``) stands in. Cells read ``rate [lo, hi] (n)``: the success rate in
percent, its 95 % Wilson interval and the number of episodes.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from kdpe_gym.grasping.execution import OUTCOMES
from kdpe_gym.grasping.splits import SPLITS
from kdpe_gym.statistics import compare_to_baseline, paired_table_markdown, wilson_interval

RECORD_INFO_KEYS: tuple[str, ...] = (
    "outcome",
    "is_success",
    "lift_height",
    "hold_time",
    "clearance",
    "num_visible",
    "split",
    "family",
    "model_name",
    "model_index",
    "view_index",
)
"""Keys of the env's final ``info`` copied into each episode record."""

METHOD_LABELS = {"oracle": "Oracle (ground truth)", "partial": "Partial view"}
"""Row labels of the known methods (others are shown by name)."""


def _ordered(values: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(values))


def is_success(record: dict[str, Any]) -> bool:
    """Whether a record's grasp succeeded (a crashed episode never does)."""
    if record.get("error"):
        return False
    if "success" in record and record["success"] is not None:
        return bool(record["success"])
    if record.get("is_success") is not None:
        return bool(record["is_success"])
    return record.get("outcome") == "success"


def split_label(record: dict[str, Any]) -> str:
    """The record's split (``split``, else ``column``, else ``env_id``)."""
    return str(record.get("split") or record.get("column") or record.get("env_id") or "all")


def outcome_of(record: dict[str, Any]) -> str:
    """The outcome, ``"error"`` for a crashed episode."""
    if record.get("error"):
        return "error"
    return str(record.get("outcome") or ("success" if is_success(record) else "none"))


def cell_text(successes: int, n: int) -> str:
    """``rate [lo, hi] (n)`` in percent, or ``–`` without episodes."""
    if n == 0:
        return "–"
    lo, hi = wilson_interval(successes, n)
    return f"{100 * successes / n:.1f} [{100 * lo:.0f}, {100 * hi:.0f}] ({n})"


def _tally(records: list[dict[str, Any]], key) -> dict[tuple[str, str], list[int]]:
    out: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
    for r in records:
        cell = out[(r["method"], key(r))]
        cell[0] += int(is_success(r))
        cell[1] += 1
    return out


def _label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def _split_order(records: list[dict[str, Any]]) -> list[str]:
    seen = _ordered(split_label(r) for r in records)
    return [s for s in SPLITS if s in seen] + [s for s in seen if s not in SPLITS]


def success_table(records: list[dict[str, Any]]) -> str:
    """Rows methods, columns splits (and all episodes pooled)."""
    methods = _ordered(r["method"] for r in records)
    splits = _split_order(records)
    tally = _tally(records, split_label)
    pooled = _tally(records, lambda r: "all")
    lines = [
        "| Method | " + " | ".join(splits) + " | all |",
        "|---|" + "---:|" * (len(splits) + 1),
    ]
    for m in methods:
        cells = [cell_text(*tally.get((m, s), [0, 0])) for s in splits]
        lines.append(
            f"| {_label(m)} | " + " | ".join(cells) + f" | {cell_text(*pooled[(m, 'all')])} |"
        )
    return "\n".join(lines)


def family_table(records: list[dict[str, Any]]) -> str:
    """Rows object families, columns methods (splits pooled)."""
    methods = _ordered(r["method"] for r in records)
    families = _ordered(str(r.get("family") or "?") for r in records)
    tally = _tally(records, lambda r: str(r.get("family") or "?"))
    lines = [
        "| Family | " + " | ".join(_label(m) for m in methods) + " |",
        "|---|" + "---:|" * len(methods),
    ]
    for f in families:
        cells = [cell_text(*tally.get((m, f), [0, 0])) for m in methods]
        lines.append(f"| {f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def outcome_table(records: list[dict[str, Any]]) -> str:
    """Rows methods, columns outcomes: percent of the method's episodes (and the count)."""
    methods = _ordered(r["method"] for r in records)
    seen = _ordered(outcome_of(r) for r in records)
    outcomes = [o for o in OUTCOMES if o in seen] + [o for o in seen if o not in OUTCOMES]
    counts: dict[tuple[str, str], int] = defaultdict(int)
    totals: dict[str, int] = defaultdict(int)
    for r in records:
        counts[(r["method"], outcome_of(r))] += 1
        totals[r["method"]] += 1
    lines = [
        "| Method | " + " | ".join(outcomes) + " | mean visible points | mean lift (cm) |",
        "|---|" + "---:|" * (len(outcomes) + 2),
    ]
    for m in methods:
        n = totals[m]
        cells = [f"{100 * counts[(m, o)] / n:.1f} % ({counts[(m, o)]})" for o in outcomes]
        rs = [r for r in records if r["method"] == m]
        vis = [float(r["num_visible"]) for r in rs if r.get("num_visible") is not None]
        lift = [float(r["lift_height"]) for r in rs if r.get("lift_height") is not None]
        vis_text = f"{sum(vis) / len(vis):.0f}" if vis else "–"
        lift_text = f"{100 * sum(lift) / len(lift):.1f}" if lift else "–"
        lines.append(f"| {_label(m)} | " + " | ".join(cells) + f" | {vis_text} | {lift_text} |")
    return "\n".join(lines)


PAIRED_BASELINES: tuple[str, ...] = ("partial", "usn")
"""The methods every other one is compared with, scene by scene, when they ran."""


def paired_table(
    records: list[dict[str, Any]], baselines: Iterable[str] = PAIRED_BASELINES
) -> str | None:
    """Each method against each baseline that ran, on the scenes both ran: per split (paired
    on the env seed) and over all splits (paired on split and env seed). Exact McNemar on the
    discordant scenes and a paired bootstrap interval of the difference
    (:func:`kdpe_gym.statistics.compare_to_baseline`); a crashed episode is a failure, as in
    the success table. ``None`` when no baseline ran."""
    rows = [
        {
            "method": r["method"],
            "column": split_label(r),
            "env_seed": r["env_seed"],
            "success": is_success(r),
        }
        for r in records
        if "env_seed" in r
    ]
    pooled = [dict(r, column="all", env_seed=f"{r['column']}/{r['env_seed']}") for r in rows]
    comparisons, done = [], set()
    for baseline in baselines:
        if any(r["method"] == baseline for r in rows):
            comparisons += [
                dataclasses.replace(c, method=_label(c.method), baseline=_label(c.baseline))
                for c in compare_to_baseline(rows + pooled, baseline)
                if c.method not in done  # that pair is already shown the other way round
            ]
            done.add(baseline)
    return paired_table_markdown(comparisons) if comparisons else None


def report_markdown(records: list[dict[str, Any]]) -> str:
    """The grasping section of a benchmark report (three tables, the paired comparisons with
    the partial view and USN when they ran, and the errors, if any)."""
    if not records:
        return "No grasping records."
    parts = [
        "Success rate, % [95 % Wilson interval] (episodes), per split:",
        "",
        success_table(records),
        "",
        "Per object family (splits pooled):",
        "",
        family_table(records),
        "",
        "Outcomes:",
        "",
        outcome_table(records),
    ]
    paired = paired_table(records)
    if paired:
        parts += [
            "",
            "Paired on the same scenes (success in %; b / c: scenes where the method / the "
            "baseline alone succeeded; exact McNemar p; 95 % paired bootstrap interval):",
            "",
            paired,
        ]
    errors = [r for r in records if r.get("error")]
    if errors:
        parts += ["", f"Errors ({len(errors)}):", ""]
        parts += [
            f"- {r['method']} seed {r.get('env_seed', '?')}: {r['error']}" for r in errors[:20]
        ]
    return "\n".join(parts)


def report_plots(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """``grasp_success.png`` (success per split and method, Wilson error bars) and
    ``grasp_outcomes.png`` (stacked outcome shares per method) in ``out_dir``."""
    if not records:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    methods = _ordered(r["method"] for r in records)
    splits = _split_order(records)
    tally = _tally(records, split_label)
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(splits), 3.6))
    width = 0.8 / max(1, len(methods))
    for k, m in enumerate(methods):
        rates, lows, highs = [], [], []
        for s in splits:
            succ, n = tally.get((m, s), [0, 0])
            rate = 100 * succ / n if n else np.nan
            lo, hi = wilson_interval(succ, n) if n else (np.nan, np.nan)
            rates.append(rate)
            lows.append(rate - 100 * lo)
            highs.append(100 * hi - rate)
        x = np.arange(len(splits)) + (k - (len(methods) - 1) / 2) * width
        ax.bar(x, rates, width, yerr=[lows, highs], capsize=3, label=_label(m))
    ax.set_xticks(np.arange(len(splits)), splits)
    ax.set_ylabel("grasp success (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    fig.tight_layout()
    success_png = out_dir / "grasp_success.png"
    fig.savefig(success_png, dpi=120)
    plt.close(fig)

    seen = _ordered(outcome_of(r) for r in records)
    outcomes = [o for o in OUTCOMES if o in seen] + [o for o in seen if o not in OUTCOMES]
    fig, ax = plt.subplots(figsize=(2.0 + 1.2 * len(methods), 3.6))
    bottom = np.zeros(len(methods))
    for o in outcomes:
        share = np.array(
            [
                100
                * sum(1 for r in records if r["method"] == m and outcome_of(r) == o)
                / max(1, sum(1 for r in records if r["method"] == m))
                for m in methods
            ]
        )
        ax.bar(range(len(methods)), share, 0.6, bottom=bottom, label=o)
        bottom += share
    ax.set_xticks(range(len(methods)), [_label(m) for m in methods], fontsize=8)
    ax.set_ylabel("episodes (%)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    outcomes_png = out_dir / "grasp_outcomes.png"
    fig.savefig(outcomes_png, dpi=120)
    plt.close(fig)
    return [success_png, outcomes_png]
