"""Paired statistics for methods evaluated on the same episodes, and the Wilson interval.

Every method of a benchmark run replays the same env seeds and the same diffusion noise as the
DP baseline, so two methods' outcomes on one episode are paired: comparing them episode by
episode removes the scene-to-scene variance that separate Wilson intervals carry. For a method
A against a baseline B over n shared episodes:

- **difference**: mean over episodes of (success of A − success of B), a fraction in [−1, 1].
  When a side has several repeats (the stochastic DP baseline), its success on an episode is
  the mean over those repeats, so the difference equals the difference of the table's mean
  success rates when every episode has every repeat.
- **discordant counts** b (episodes where A does better than B) and c (B better than A), and
  the **exact two-sided McNemar p-value**: under H0 each discordant episode is A's with
  probability ½, so p = P(|X − (b+c)/2| ≥ |b − (b+c)/2|) for X ~ Binomial(b + c, ½)
  (``scipy.stats.binomtest``). With one repeat on each side this is McNemar's exact test;
  with repeats averaged first it is the exact sign test on the per-episode differences.
- **paired bootstrap interval**: the percentile interval of the difference over episodes
  resampled with replacement (each episode keeps its repeats together), from a seeded
  ``numpy.random.Generator`` (``scipy.stats.bootstrap``, percentile method).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import binomtest, bootstrap

Z_95 = 1.959964
"""The standard normal quantile of a two-sided 95 % interval."""

PAIR_KEYS: tuple[str, ...] = ("column", "env_seed")
"""Record fields that identify one shared episode (its report column and its env seed)."""


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion, as fractions within [0, 1].

    All-success and all-failure cells get the exact bound 1.0 and 0.0 (the formula reaches them
    only up to rounding); ``n = 0`` gives ``(nan, nan)``: no episodes, no interval.
    """
    if isinstance(successes, bool) or isinstance(n, bool):
        raise ValueError("successes and n must be integer counts, not booleans")
    if int(successes) != successes or int(n) != n:
        raise ValueError(f"successes and n must be integers, got {successes!r} and {n!r}")
    successes, n = int(successes), int(n)
    if n < 0 or not 0 <= successes <= max(n, 0):
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f"z must be a positive finite quantile, got {z!r}")
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    low = 0.0 if successes == 0 else min(1.0, max(0.0, center - half))
    high = 1.0 if successes == n else min(1.0, max(0.0, center + half))
    return (low, high)


def mcnemar_exact_p(b: int, c: int) -> float:
    """The exact two-sided McNemar p-value for ``b`` and ``c`` discordant pairs.

    Under H0 each discordant pair falls either way with probability ½; the p-value is the
    binomial probability of a split at least as uneven as (b, c). No discordant pair: 1.0.
    """
    for name, value in (("b", b), ("c", c)):
        if isinstance(value, bool) or int(value) != value or value < 0:
            raise ValueError(f"{name} must be a non-negative integer count, got {value!r}")
    b, c = int(b), int(c)
    if b + c == 0:
        return 1.0
    return float(min(1.0, binomtest(b, b + c, 0.5, alternative="two-sided").pvalue))


def paired_bootstrap_interval(
    differences: Sequence[float] | np.ndarray,
    *,
    resamples: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of per-episode paired differences.

    ``scipy.stats.bootstrap`` draws the episodes with replacement ``resamples`` times from
    ``numpy.random.default_rng(seed)``, so the same inputs and seed give the same interval bit
    for bit. A single episode gives the degenerate interval (d, d).
    """
    d = np.asarray(differences, dtype=np.float64).reshape(-1)
    if d.size == 0:
        raise ValueError("the bootstrap needs at least one paired episode")
    if not np.isfinite(d).all():
        raise ValueError("paired differences must be finite numbers")
    if int(resamples) != resamples or resamples < 1:
        raise ValueError(f"resamples must be a positive integer, got {resamples!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    if d.size == 1:  # one episode: every resample is that episode
        return (float(d[0]), float(d[0]))
    result = bootstrap(
        (d,),
        np.mean,
        n_resamples=int(resamples),
        confidence_level=confidence,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(seed),
    )
    return (float(result.confidence_interval.low), float(result.confidence_interval.high))


@dataclass(frozen=True)
class PairedComparison:
    """A method against a baseline over their shared episodes (see the module docstring).

    Attributes:
        method, baseline: the two method names.
        column: the report column compared, or ``"all"`` for every column pooled.
        n: shared episodes.
        method_rate, baseline_rate: mean success over those episodes (fractions).
        difference: ``method_rate − baseline_rate``.
        b: episodes where the method did better; c: where the baseline did.
        p_value: exact two-sided McNemar / sign-test p-value of (b, c).
        interval: paired bootstrap interval of ``difference``.
        confidence: the interval's level.
    """

    method: str
    baseline: str
    column: str
    n: int
    method_rate: float
    baseline_rate: float
    difference: float
    b: int
    c: int
    p_value: float
    interval: tuple[float, float]
    confidence: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (the interval as two numbers)."""
        return {
            "method": self.method,
            "baseline": self.baseline,
            "column": self.column,
            "n": self.n,
            "method_rate": self.method_rate,
            "baseline_rate": self.baseline_rate,
            "difference": self.difference,
            "b": self.b,
            "c": self.c,
            "p_value": self.p_value,
            "interval_lo": self.interval[0],
            "interval_hi": self.interval[1],
            "confidence": self.confidence,
        }


def _episode_success(
    records: Iterable[Mapping[str, Any]], method: str, keys: Sequence[str]
) -> dict[tuple, float]:
    """Mean success over repeats of ``method``'s records, per shared-episode key."""
    outcomes: dict[tuple, list[float]] = defaultdict(list)
    for record in records:
        if record.get("method") != method:
            continue
        missing = [k for k in (*keys, "success") if k not in record]
        if missing:
            raise ValueError(
                f"a {method} record lacks {missing}; paired statistics need each record's "
                f"{list(keys)} and success"
            )
        outcomes[tuple(record[k] for k in keys)].append(float(bool(record["success"])))
    return {key: float(np.mean(values)) for key, values in outcomes.items()}


def paired_comparison(
    records: Iterable[Mapping[str, Any]],
    method: str,
    baseline: str = "dp",
    *,
    column: str | None = None,
    keys: Sequence[str] = PAIR_KEYS,
    resamples: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> PairedComparison:
    """Compare ``method`` with ``baseline`` on the episodes both ran.

    Records are paired on ``keys`` (default: report column and env seed; add e.g. a training
    seed's field when a column holds several checkpoints); repeats of one episode are averaged
    first. ``column`` restricts the comparison to one report column (``None``: all records).
    Episodes that only one method ran are left out. Raises ``ValueError`` when the two methods
    share no episode.
    """
    records = list(records)
    if column is not None:
        if "column" not in keys:
            raise ValueError("column= needs 'column' among the pairing keys")
        records = [r for r in records if r.get("column") == column]
    ours = _episode_success(records, method, keys)
    theirs = _episode_success(records, baseline, keys)
    shared = sorted(set(ours) & set(theirs), key=repr)
    if not shared:
        where = f" in column {column!r}" if column is not None else ""
        raise ValueError(
            f"{method} and {baseline} share no episode{where} (paired on {list(keys)}); run "
            "both methods on the same env seeds"
        )
    a = np.array([ours[k] for k in shared])
    base = np.array([theirs[k] for k in shared])
    diff = a - base
    b = int((diff > 0).sum())
    c = int((diff < 0).sum())
    return PairedComparison(
        method=method,
        baseline=baseline,
        column=column if column is not None else "all",
        n=len(shared),
        method_rate=float(a.mean()),
        baseline_rate=float(base.mean()),
        difference=float(diff.mean()),
        b=b,
        c=c,
        p_value=mcnemar_exact_p(b, c),
        interval=paired_bootstrap_interval(
            diff, resamples=resamples, confidence=confidence, seed=seed
        ),
        confidence=confidence,
    )


def compare_to_baseline(
    records: Iterable[Mapping[str, Any]],
    baseline: str = "dp",
    *,
    resamples: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> list[PairedComparison]:
    """Every other method against ``baseline``, per report column, in first-seen order.

    Columns where a method and the baseline share no episode are skipped. When the records
    name their ``checkpoint`` (a column holding several training seeds), an episode is paired
    within its checkpoint: the same scene under two trained policies is two pairs, not one
    averaged pair.
    """
    records = list(records)
    keys = (*PAIR_KEYS, "checkpoint") if all("checkpoint" in r for r in records) else PAIR_KEYS
    columns = list(dict.fromkeys(r["column"] for r in records if "column" in r))
    methods = [m for m in dict.fromkeys(r["method"] for r in records) if m != baseline]
    out = []
    for method in methods:
        for col in columns:
            in_column = [r for r in records if r.get("column") == col]
            ours = _episode_success(in_column, method, keys)
            theirs = _episode_success(in_column, baseline, keys)
            if not set(ours) & set(theirs):
                continue
            out.append(
                paired_comparison(
                    in_column,
                    method,
                    baseline,
                    column=col,
                    keys=keys,
                    resamples=resamples,
                    confidence=confidence,
                    seed=seed,
                )
            )
    return out


def paired_table_markdown(comparisons: Sequence[PairedComparison]) -> str:
    """The comparisons as a Markdown table: rates, difference in points, b/c, p, interval."""
    lines = [
        "| Method | vs | Column | n | rate | baseline | Δ (points) | b / c | McNemar p | "
        "bootstrap interval |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cmp in comparisons:
        lo, hi = cmp.interval
        lines.append(
            f"| {cmp.method} | {cmp.baseline} | {cmp.column} | {cmp.n} | "
            f"{100 * cmp.method_rate:.1f} | {100 * cmp.baseline_rate:.1f} | "
            f"{100 * cmp.difference:+.1f} | {cmp.b} / {cmp.c} | {cmp.p_value:.3g} | "
            f"[{100 * lo:+.1f}, {100 * hi:+.1f}] |"
        )
    return "\n".join(lines)
