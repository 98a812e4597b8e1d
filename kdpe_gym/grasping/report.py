"""The grasping family's report: grasp success and outcomes, plus Table 6.1 when completions ran.

Grasp success per split, per object family and the outcome breakdown come from
:mod:`kdpe_gym.grasping.success`. When records carry a completion's scores (the completion
methods' ``episode_stats``: ``jaccard``, Chamfer, F-score, timings), the Table 6.1 layout and
the completion details of :mod:`kdpe_gym.grasping.completion.report` follow, with its per-family
plot.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import kdpe_gym.grasping.success as grasping
from kdpe_gym.grasping.completion import report as completion

RECORD_INFO_KEYS: tuple[str, ...] = tuple(
    dict.fromkeys((*grasping.RECORD_INFO_KEYS, *completion.RECORD_INFO_KEYS))
)
"""The grasp env's final-``info`` keys both reports read."""


def _has_completions(records: list[dict[str, Any]]) -> bool:
    return any(r.get("jaccard") is not None for r in records)


def report_markdown(records: list[dict[str, Any]]) -> str:
    """Grasping tables, then the completion tables if any method completed the cloud."""
    parts = [grasping.report_markdown(records)]
    if _has_completions(records):
        parts += [
            "### Completion quality (Table 6.1 layout: Jaccard on the 40³ grid, normalised "
            "frame; methods without a completion are left out)",
            completion.jaccard_table(records),
            "### Completion details",
            completion.quality_table(records),
            "![grasp success per object family](grasp_success_by_family.png)",
        ]
    return "\n\n".join(parts)


def report_plots(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """The grasping plots, and the completion plots when completions ran."""
    paths = grasping.report_plots(records, out_dir)
    if _has_completions(records):
        paths += completion.report_plots(records, out_dir)
    return paths
