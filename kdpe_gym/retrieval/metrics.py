"""ConCon-Chi's retrieval metrics, per query and averaged, with the benchmark's breakdowns.

Definitions (those of the official code, hsp-iit/concon-chi_benchmark): sort the pool by
descending score; rank_1 < rank_2 < ... < rank_G are the 1-based ranks of the G ground-truth
images. Then, per query,

- ``RR`` = 1 / rank_1 (reciprocal rank of the first hit);
- ``hit@k`` = 1 if rank_1 <= k, else 0 (reported as ``R@k``: a hit rate, not a recall);
- ``AP`` = (1/G) Σ_i i / rank_i;
- ``AP@k`` = Σ_{rank_i <= k} (i / rank_i) / min(G, k).

Means over queries are ``mRR``, ``mAP``, ``mAP@k`` and ``R@k``.

**Ties are broken deterministically and pessimistically**: a ground-truth image tied in score
with other images ranks after every non-ground-truth image of the same score, so a constant
score vector ranks every ground truth last and a tie never helps the method. (``torch.argsort``
in the official code leaves tie order to the sort implementation.) Among ground-truth images
with equal scores the order does not matter: the metrics depend only on the set of ranks.

torchmetrics agrees on RR (``RetrievalMRR``), AP (``RetrievalMAP()`` without ``top_k``) and
hit@k (``RetrievalHitRate(top_k=k)``) when scores are positive and untied (torchmetrics ≥ 1.8
treats targets whose score is ≤ 0 as irrelevant). ``RetrievalMAP(top_k=k)`` is *not* AP@k:
it divides by the number of hits found in the top k, not by min(G, k).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from kdpe_gym.retrieval.datasets import Concept, Query

CUTOFFS: tuple[int, ...] = (1, 5, 10)
"""The k of AP@k and hit@k reported everywhere."""

QUERY_METRIC_KEYS: tuple[str, ...] = (
    "RR",
    "AP",
    *(f"AP@{k}" for k in CUTOFFS),
    *(f"hit@{k}" for k in CUTOFFS),
)
"""Keys of :func:`query_metrics` (the env's per-step ``info``)."""

MEAN_METRIC_KEYS: tuple[str, ...] = (
    "mRR",
    "mAP",
    *(f"mAP@{k}" for k in CUTOFFS),
    *(f"R@{k}" for k in CUTOFFS),
)
"""Keys of :func:`mean_metrics` (the env's final ``info`` and the report's columns)."""

_MEAN_OF = dict(zip(QUERY_METRIC_KEYS, MEAN_METRIC_KEYS, strict=True))


def ground_truth_ranks(scores: np.ndarray, ground_truth: Sequence[int]) -> np.ndarray:
    """1-based ranks of the ground-truth images in descending score order, ascending.

    Ties are pessimistic: a ground truth ranks after every non-ground-truth image with the
    same score. ``scores`` is a 1-D finite array over the pool; ``ground_truth`` holds distinct
    pool indices.

    Raises:
        ValueError: scores not 1-D or not finite, an empty ground truth, indices out of range.
    """
    values = np.asarray(scores, dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"scores must be 1-D (one per pool image), got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise ValueError(f"scores must be finite; score {bad} is {values[bad]}")
    targets = np.unique(np.asarray(ground_truth, dtype=np.int64))
    if targets.size == 0:
        raise ValueError("the ground truth is empty: a query needs at least one relevant image")
    if targets[0] < 0 or targets[-1] >= values.size:
        raise ValueError(
            f"ground-truth indices must lie in [0, {values.size}), got {targets[0]}..{targets[-1]}"
        )
    all_sorted = np.sort(values)
    target_sorted = np.sort(values[targets])
    target_desc = target_sorted[::-1]
    above_all = values.size - np.searchsorted(all_sorted, target_desc, side="right")
    equal_all = np.searchsorted(all_sorted, target_desc, side="right") - np.searchsorted(
        all_sorted, target_desc, side="left"
    )
    above_targets = target_desc.size - np.searchsorted(target_sorted, target_desc, side="right")
    equal_targets = np.searchsorted(target_sorted, target_desc, side="right") - np.searchsorted(
        target_sorted, target_desc, side="left"
    )
    tied_others = equal_all - equal_targets
    order_among_tied_targets = np.arange(target_desc.size) - above_targets
    return above_all + tied_others + order_among_tied_targets + 1


def metrics_from_ranks(ranks: np.ndarray, cutoffs: Sequence[int] = CUTOFFS) -> dict[str, float]:
    """RR, AP, AP@k and hit@k of one query from its ascending ground-truth ranks."""
    ranks = np.asarray(ranks, dtype=np.float64)
    precision_at_hits = np.arange(1, ranks.size + 1) / ranks
    result = {"RR": float(1.0 / ranks[0]), "AP": float(precision_at_hits.mean())}
    for k in cutoffs:
        within = ranks <= k
        result[f"AP@{k}"] = float(precision_at_hits[within].sum() / min(ranks.size, k))
    for k in cutoffs:
        result[f"hit@{k}"] = float(ranks[0] <= k)
    return result


def query_metrics(
    scores: np.ndarray, ground_truth: Sequence[int], cutoffs: Sequence[int] = CUTOFFS
) -> dict[str, float]:
    """RR, AP, AP@k and hit@k of one query (keys :data:`QUERY_METRIC_KEYS`)."""
    return metrics_from_ranks(ground_truth_ranks(scores, ground_truth), cutoffs)


def mean_metrics(per_query: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Means over queries: ``mRR``, ``mAP``, ``mAP@k``, ``R@k`` (keys :data:`MEAN_METRIC_KEYS`).

    An empty sequence gives NaN for every key (no query, no score), never zeros.
    """
    if not per_query:
        return {key: float("nan") for key in MEAN_METRIC_KEYS}
    return {
        _MEAN_OF[key]: float(np.mean([metrics[key] for metrics in per_query]))
        for key in QUERY_METRIC_KEYS
    }


def breakdowns(
    per_query: Sequence[Mapping[str, float]],
    queries: Sequence[Query],
    concepts: Sequence[Concept],
) -> dict[str, dict[str, dict[str, Any]]]:
    """The benchmark's breakdowns of the means, as ``{axis: {group: means + "queries"}}``.

    Axes: ``kind`` (a query with several kinds counts in each), ``concepts`` (``single`` /
    ``multi``), ``concept_type`` (``chimeric`` when any of the query's concepts is a chimera,
    else ``common``). ``per_query[i]`` holds the metrics of ``queries[i]``.
    """
    if len(per_query) != len(queries):
        raise ValueError(
            f"{len(per_query)} metric rows for {len(queries)} queries: they must pair up"
        )
    groups: dict[str, dict[str, list[Mapping[str, float]]]] = {
        "kind": {},
        "concepts": {},
        "concept_type": {},
    }
    for metrics, query in zip(per_query, queries, strict=True):
        for kind in query.kinds:
            groups["kind"].setdefault(kind, []).append(metrics)
        groups["concepts"].setdefault("multi" if query.is_multi_concept else "single", []).append(
            metrics
        )
        chimeric = any(concepts[cid].chimeric for cid in query.concept_ids)
        groups["concept_type"].setdefault("chimeric" if chimeric else "common", []).append(metrics)
    return {
        axis: {
            name: {**mean_metrics(rows), "queries": len(rows)}
            for name, rows in sorted(members.items())
        }
        for axis, members in groups.items()
    }


def top_retrieved(scores: np.ndarray, count: int) -> tuple[int, ...]:
    """The pool indices of the ``count`` best scores, best first (ties: lower index first)."""
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    return tuple(int(i) for i in order[:count])


def recognition_f1(
    queries: Sequence[Query],
    retrieved: Sequence[Sequence[int]],
    pool_concepts: Sequence[frozenset[int]],
    pool_contexts: Sequence[frozenset[str]],
    concepts: Sequence[Concept],
) -> dict[str, float]:
    """Concept and context recognition F1 of a ranking (the thesis' Table 7.3), in [0, 1].

    For each single-concept query, the first N retrieved images (N = its ground-truth count,
    ``retrieved[i]``) are classified: the query's concept (or context) is the label, each image's
    concept (or context) the prediction; images showing several concepts are left out, and an
    image that shows no concept of the table (a negative) predicts "none". F1 is accumulated per
    concept (per context) over its queries — a prediction of concept c in another concept's
    query is a false positive of c, every miss a false negative of the query's concept — and
    averaged over all, chimeric and common concepts, and over contexts.

    Returns ``F1_concepts``, ``F1_concepts_chimeric``, ``F1_concepts_common``, ``F1_contexts``
    (NaN where a group is empty).
    """
    if len(queries) != len(retrieved):
        raise ValueError(f"{len(retrieved)} rankings for {len(queries)} queries")
    counts: dict[str, dict[Any, list[int]]] = {"concept": {}, "context": {}}

    def add(axis: str, label: Any, predicted: Any) -> None:
        table = counts[axis]
        table.setdefault(label, [0, 0, 0])
        if predicted == label:
            table[label][0] += 1
            return
        table[label][2] += 1
        if predicted is not None:
            table.setdefault(predicted, [0, 0, 0])[1] += 1

    for query, ranking in zip(queries, retrieved, strict=True):
        if query.is_multi_concept or not query.concept_ids:
            continue
        for index in ranking:
            shown = pool_concepts[index]
            if len(shown) > 1:
                continue
            add("concept", query.concept_ids[0], next(iter(shown)) if shown else None)
            context = pool_contexts[index]
            add("context", query.context, next(iter(context)) if len(context) == 1 else None)

    def f1(rows: dict[Any, list[int]], keep) -> float:
        values = [
            2 * tp / (2 * tp + fp + fn) for label, (tp, fp, fn) in rows.items() if keep(label)
        ]
        return float(np.mean(values)) if values else float("nan")

    queried = {q.concept_ids[0] for q in queries if len(q.concept_ids) == 1}
    concept_rows = {k: v for k, v in counts["concept"].items() if k in queried}
    queried_contexts = {q.context for q in queries if len(q.concept_ids) == 1}
    context_rows = {k: v for k, v in counts["context"].items() if k in queried_contexts}
    return {
        "F1_concepts": f1(concept_rows, lambda c: True),
        "F1_concepts_chimeric": f1(concept_rows, lambda c: concepts[c].chimeric),
        "F1_concepts_common": f1(concept_rows, lambda c: not concepts[c].chimeric),
        "F1_contexts": f1(context_rows, lambda c: True),
    }


PAIRED_GROUPS: dict[str, tuple[str, ...]] = {
    "all": (),
    "context-heavy": ("recontextualization", "action", "interaction_object", "interaction_concept"),
    "recontextualization": ("recontextualization",),
    "action": ("action",),
    "interaction": ("interaction_object", "interaction_concept"),
}
"""Query groups of the paired comparisons, fixed before any run: every query (``all``), the
context-heavy kinds together and one by one (a query belongs to a group when one of its kinds
is listed; ``()`` means every query)."""


def paired_group_positions(queries: Sequence[Query]) -> dict[str, list[int]]:
    """Per :data:`PAIRED_GROUPS` group, the positions in ``queries`` of its members."""
    return {
        name: [i for i, query in enumerate(queries) if not kinds or set(query.kinds) & set(kinds)]
        for name, kinds in PAIRED_GROUPS.items()
    }
