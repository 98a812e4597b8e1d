"""Paired statistics: McNemar against hand-computed cases, the clamped Wilson interval, the
seeded paired bootstrap, and the pairing of benchmark records."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

from kdpe_gym.statistics import (
    compare_to_baseline,
    mcnemar_exact_p,
    paired_bootstrap_interval,
    paired_comparison,
    paired_table_markdown,
    wilson_interval,
)


@pytest.mark.parametrize(
    ("b", "c", "p"),
    [
        # 2 · P(X ≤ 1), X ~ Bin(7, ½) = 2 · (1 + 7) / 128
        (1, 6, 0.125),
        (6, 1, 0.125),
        # 2 · P(X = 0), X ~ Bin(5, ½) = 2 / 32
        (0, 5, 0.0625),
        # 2 · (1 + 12 + 66) / 4096
        (2, 10, 158 / 4096),
        (5, 5, 1.0),
        (0, 0, 1.0),
        (0, 1, 1.0),
    ],
)
def test_mcnemar_exact_p_matches_hand_computed_binomial_sums(b, c, p):
    assert mcnemar_exact_p(b, c) == pytest.approx(p, rel=1e-12)


def test_mcnemar_equals_the_doubled_binomial_tail_for_every_small_split():
    for n in range(1, 16):
        for b in range(n + 1):
            k = min(b, n - b)
            tail = sum(comb(n, i) for i in range(k + 1)) / 2**n
            assert mcnemar_exact_p(b, n - b) == pytest.approx(min(1.0, 2 * tail), rel=1e-12)


def test_mcnemar_rejects_negative_or_fractional_counts():
    with pytest.raises(ValueError, match="non-negative integer"):
        mcnemar_exact_p(-1, 3)
    with pytest.raises(ValueError, match="non-negative integer"):
        mcnemar_exact_p(1.5, 3)


@pytest.mark.parametrize("n", range(1, 31))
def test_wilson_all_success_and_all_failure_reach_the_exact_bounds(n):
    lo, hi = wilson_interval(n, n)
    assert hi == 1.0 and 0.0 <= lo < 1.0
    lo, hi = wilson_interval(0, n)
    assert lo == 0.0 and 0.0 < hi <= 1.0
    for k in range(n + 1):
        lo, hi = wilson_interval(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_matches_the_textbook_value_and_the_four_of_four_case():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(4, 4)[1] == 1.0
    assert all(np.isnan(wilson_interval(0, 0)))
    with pytest.raises(ValueError, match="successes <= n"):
        wilson_interval(5, 4)
    with pytest.raises(ValueError, match="integers"):
        wilson_interval(2.5, 4)


def test_paired_bootstrap_is_seeded_and_brackets_the_mean():
    rng = np.random.default_rng(0)
    diff = rng.choice([-1.0, 0.0, 1.0], size=40, p=[0.2, 0.5, 0.3])
    a = paired_bootstrap_interval(diff, resamples=2000, seed=7)
    assert a == paired_bootstrap_interval(diff, resamples=2000, seed=7)
    assert a[0] <= diff.mean() <= a[1]
    assert -1.0 <= a[0] < a[1] <= 1.0
    assert paired_bootstrap_interval(np.ones(10), resamples=100) == (1.0, 1.0)
    assert paired_bootstrap_interval([-1.0], resamples=100) == (-1.0, -1.0)
    wide = paired_bootstrap_interval(diff, resamples=2000, confidence=0.99, seed=7)
    assert wide[0] <= a[0] and wide[1] >= a[1]
    with pytest.raises(ValueError, match="at least one"):
        paired_bootstrap_interval([])


def _records() -> list[dict]:
    """DP (3 repeats) and KDPE (1 repeat) on 6 shared Lift mh episodes, plus 1 DP-only one."""
    dp = {  # env_seed -> successes of repeats 0, 1, 2
        0: (1, 1, 1),
        1: (0, 0, 0),
        2: (1, 0, 0),
        3: (0, 0, 1),
        4: (1, 1, 0),
        5: (0, 0, 0),
        6: (1, 1, 1),  # KDPE did not run this one
    }
    kdpe = {0: 1, 1: 1, 2: 0, 3: 1, 4: 0, 5: 0}
    records = [
        {"method": "dp", "column": "Lift mh", "env_seed": s, "repeat": r, "success": bool(v)}
        for s, reps in dp.items()
        for r, v in enumerate(reps)
    ]
    records += [
        {"method": "kdpe", "column": "Lift mh", "env_seed": s, "repeat": 0, "success": bool(v)}
        for s, v in kdpe.items()
    ]
    return records


def test_pairing_averages_repeats_and_counts_discordant_episodes():
    cmp = paired_comparison(_records(), "kdpe", "dp", resamples=500)
    assert cmp.n == 6  # seed 6 has no KDPE episode
    # per-episode DP means: 1, 0, 1/3, 1/3, 2/3, 0; KDPE: 1, 1, 0, 1, 0, 0
    assert cmp.baseline_rate == pytest.approx((1 + 0 + 1 / 3 + 1 / 3 + 2 / 3 + 0) / 6)
    assert cmp.method_rate == pytest.approx(3 / 6)
    assert cmp.difference == pytest.approx(cmp.method_rate - cmp.baseline_rate)
    assert (cmp.b, cmp.c) == (2, 2)  # KDPE better on seeds 1, 3; DP better on 2, 4
    assert cmp.p_value == 1.0
    assert cmp.interval[0] <= cmp.difference <= cmp.interval[1]
    assert cmp.to_dict()["interval_lo"] == cmp.interval[0]


def test_one_repeat_each_is_mcnemar_on_the_discordant_pairs():
    records = [r for r in _records() if r["repeat"] == 0]
    cmp = paired_comparison(records, "kdpe", "dp", resamples=200)
    # DP repeat 0: 1, 0, 1, 0, 1, 0; KDPE: 1, 1, 0, 1, 0, 0 -> b = 2 (seeds 1, 3), c = 2
    assert (cmp.b, cmp.c, cmp.n) == (2, 2, 6)
    assert cmp.difference == pytest.approx(0.0)


def test_compare_to_baseline_covers_every_method_and_column_with_shared_episodes():
    records = _records()
    records += [{**r, "column": "Lift ph"} for r in records if r["method"] == "dp"]
    comparisons = compare_to_baseline(records, resamples=200)
    assert [(c.method, c.column) for c in comparisons] == [("kdpe", "Lift mh")]
    table = paired_table_markdown(comparisons)
    assert "| kdpe | dp | Lift mh | 6 |" in table and "2 / 2" in table


def test_several_checkpoints_in_a_column_are_paired_within_each_checkpoint():
    # one scene, two training seeds: DP wins under seed A, KDPE under seed B. Averaged over
    # the seeds the scene looks tied; paired within each checkpoint it is one win each.
    records = [
        {"method": m, "column": "Lift mh", "env_seed": 0, "checkpoint": ck, "success": ok}
        for m, ck, ok in [
            ("dp", "a", True), ("kdpe", "a", False), ("dp", "b", False), ("kdpe", "b", True)
        ]
    ]  # fmt: skip
    (comparison,) = compare_to_baseline(records, resamples=200)
    assert (comparison.n, comparison.b, comparison.c) == (2, 1, 1)
    pooled = compare_to_baseline([{k: v for k, v in r.items() if k != "checkpoint"}
                                  for r in records], resamples=200)  # fmt: skip
    assert (pooled[0].n, pooled[0].b, pooled[0].c) == (1, 0, 0)


def test_pairing_errors_name_the_problem():
    with pytest.raises(ValueError, match="share no episode"):
        paired_comparison(_records(), "tr-kdpe", "dp")
    broken = [{k: v for k, v in r.items() if k != "env_seed"} for r in _records()]
    with pytest.raises(ValueError, match="lacks"):
        paired_comparison(broken, "kdpe", "dp")
