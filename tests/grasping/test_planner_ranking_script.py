"""``benchmarks/planner_ranking.py``'s rules pick what the planner's ranking would pick."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).parents[2] / "benchmarks" / "planner_ranking.py"


def _script():
    spec = importlib.util.spec_from_file_location("planner_ranking", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_rules_pick_the_deep_tier_first_and_reweight_depth() -> None:
    script = _script()
    depths = [0.15, 0.57, 0.91, 0.0]
    scores = [1.6, 1.4, 1.3, 1.7]
    picks = script.rule_picks(depths, scores)
    assert picks["min_depth=0.0"] == 3  # by score alone
    assert picks["min_depth=0.5"] == 1  # the best of the deep ones
    assert picks["min_depth=0.8"] == 2
    assert picks["w_depth=1.0"] == 2  # 1.3 + 0.75 * 0.91 beats 1.7
    assert picks["w_depth=0.5"] == 3  # 1.7 + 0 against 1.3 + 0.23
    table = script.table(
        [
            {
                "split": "train",
                "env_seed": 0,
                "method": "partial",
                "outcome": {"min_depth=0.5": "success"},
            }
        ],
        ["train"],
    )
    assert "| partial | min_depth=0.5 | 1/1 | 1/1 |" in table
    assert "| partial | min_depth=0.0 | 0/1 | 0/1 |" in table
