"""The completion report's Table 6.1 layout and plots, from plain record dicts."""

from __future__ import annotations

import math
from pathlib import Path

from kdpe_gym.benchmark.methods import method_label
from kdpe_gym.grasping.completion.report import jaccard_table, report_plots

RECORDS = [
    {"method": "hyper", "split": "train", "jaccard": 0.4, "is_success": True},
    {"method": "hyper", "split": "train", "jaccard": 0.6, "is_success": False},
    {"method": "hyper", "column": "holdout_models", "jaccard": 0.3, "is_success": True},
    {"method": "hyper", "split": "holdout_models", "jaccard": math.nan, "is_success": False},
    {"method": "varley", "split": "train", "jaccard": 0.9, "error": "RuntimeError: boom"},
    {"method": "partial", "split": "train", "is_success": False},
]
"""Two splits (one named by the report column only), a NaN Jaccard, an errored episode and a
method without Jaccard."""


def test_jaccard_table_has_one_cell_per_method_and_split() -> None:
    assert jaccard_table(RECORDS).splitlines() == [
        "| Method | training views | holdout models | thesis |",
        "|---|---:|---:|---|",
        f"| {method_label('hyper')} | 0.5000 ± 0.1000 (n=2) | 0.3000 ± 0.0000 (n=1) "
        "| 0.6712 / 0.6667 / 0.6023 |",
    ]


def test_report_plots_writes_both_figures(tmp_path: Path) -> None:
    paths = report_plots(RECORDS, tmp_path)
    assert [p.name for p in paths] == ["grasp_success_by_family.png", "completion_jaccard.png"]
    assert all(p.stat().st_size > 0 for p in paths)
