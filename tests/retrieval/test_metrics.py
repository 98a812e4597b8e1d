"""ConCon-Chi's metrics: hand-computed cases, pessimistic ties, torchmetrics cross-checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torchmetrics.retrieval import RetrievalHitRate, RetrievalMAP, RetrievalMRR

from kdpe_gym.retrieval.datasets import Concept, Query
from kdpe_gym.retrieval.metrics import (
    MEAN_METRIC_KEYS,
    breakdowns,
    ground_truth_ranks,
    mean_metrics,
    query_metrics,
)


def _scores_with_ranks(n: int, ranks: list[int]) -> tuple[np.ndarray, list[int]]:
    """Untied scores over n items where the ground truth sits at the given 1-based ranks."""
    scores = np.linspace(1.0, 0.1, n)  # item i has rank i + 1
    permutation = np.random.default_rng(0).permutation(n)
    shuffled = scores[permutation]  # item j now has the score of rank permutation[j] + 1
    rank_of_item = permutation + 1
    ground_truth = [int(np.flatnonzero(rank_of_item == r)[0]) for r in ranks]
    return shuffled, ground_truth


def test_hand_computed_case_of_the_issue() -> None:
    scores, ground_truth = _scores_with_ranks(10, [1, 7, 9])
    assert ground_truth_ranks(scores, ground_truth).tolist() == [1, 7, 9]
    m = query_metrics(scores, ground_truth)
    assert m["AP"] == pytest.approx((1 + 2 / 7 + 3 / 9) / 3)
    assert round(m["AP"], 4) == 0.5397
    assert m["AP@5"] == pytest.approx(1 / 3)
    assert m["AP@1"] == pytest.approx(1.0)
    assert m["AP@10"] == pytest.approx(m["AP"])
    assert m["hit@5"] == 1.0 and m["hit@1"] == 1.0 and m["RR"] == 1.0


def test_first_hit_late() -> None:
    scores, ground_truth = _scores_with_ranks(20, [6, 12])
    m = query_metrics(scores, ground_truth)
    assert m["RR"] == pytest.approx(1 / 6)
    assert m["hit@1"] == 0.0 and m["hit@5"] == 0.0 and m["hit@10"] == 1.0
    assert m["AP@5"] == 0.0
    assert m["AP@10"] == pytest.approx((1 / 6) / 2)
    assert m["AP"] == pytest.approx((1 / 6 + 2 / 12) / 2)


def test_ties_are_pessimistic() -> None:
    constant = np.zeros(10)
    assert ground_truth_ranks(constant, [2, 5]).tolist() == [9, 10]
    # a ground truth tied with one other image ranks after it
    assert ground_truth_ranks(np.array([1.0, 1.0, 0.0]), [0]).tolist() == [2]
    assert ground_truth_ranks(np.array([1.0, 1.0, 0.0]), [1]).tolist() == [2]
    # two tied ground truths above everything else take ranks 1 and 2
    assert ground_truth_ranks(np.array([3.0, 3.0, 1.0, 2.0]), [0, 1]).tolist() == [1, 2]
    # a method cannot gain by tying: a constant vector scores as badly as the worst order
    worst = np.arange(10, dtype=float)[::-1].copy()
    worst_case = query_metrics(worst, [8, 9])
    assert query_metrics(constant, [8, 9]) == worst_case
    assert query_metrics(constant, [0, 1]) == worst_case


def _brute_force_ranks(scores: np.ndarray, ground_truth: list[int]) -> list[int]:
    """Independent definition: sort by (-score, ground truth last, index)."""
    is_gt = np.zeros(scores.size, dtype=int)
    is_gt[ground_truth] = 1
    order = np.lexsort((np.arange(scores.size), is_gt, -scores))
    return sorted(int(np.flatnonzero(order == g)[0]) + 1 for g in ground_truth)


def test_ranks_match_a_brute_force_sort_with_many_ties() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(2, 40))
        scores = rng.integers(0, 4, size=n).astype(float)  # heavy ties
        size = int(rng.integers(1, n + 1))
        ground_truth = sorted(int(i) for i in rng.choice(n, size, replace=False))
        assert ground_truth_ranks(scores, ground_truth).tolist() == _brute_force_ranks(
            scores, ground_truth
        )


def _random_queries(seed: int, queries: int = 60) -> tuple[list[np.ndarray], list[list[int]]]:
    rng = np.random.default_rng(seed)
    all_scores, all_targets = [], []
    for _ in range(queries):
        n = int(rng.integers(15, 60))
        # positive, untied scores: torchmetrics >= 1.8 ignores targets scored <= 0
        all_scores.append(rng.permutation(np.linspace(0.01, 1.0, n)))
        size = int(rng.integers(1, 8))
        all_targets.append(sorted(int(i) for i in rng.choice(n, size, replace=False)))
    return all_scores, all_targets


def _torchmetrics(metric, all_scores, all_targets) -> float:
    preds, target, indexes = [], [], []
    for query, (scores, ground_truth) in enumerate(zip(all_scores, all_targets, strict=True)):
        relevant = np.zeros(scores.size, dtype=bool)
        relevant[ground_truth] = True
        preds.append(torch.tensor(scores, dtype=torch.float64))
        target.append(torch.tensor(relevant))
        indexes.append(torch.full((scores.size,), query, dtype=torch.long))
    metric.update(torch.cat(preds), torch.cat(target), indexes=torch.cat(indexes))
    return float(metric.compute())


def test_means_agree_with_torchmetrics() -> None:
    all_scores, all_targets = _random_queries(2)
    ours = mean_metrics([query_metrics(s, g) for s, g in zip(all_scores, all_targets, strict=True)])
    assert ours["mRR"] == pytest.approx(_torchmetrics(RetrievalMRR(), all_scores, all_targets))
    assert ours["mAP"] == pytest.approx(_torchmetrics(RetrievalMAP(), all_scores, all_targets))
    for k in (1, 5, 10):
        hit_rate = _torchmetrics(RetrievalHitRate(top_k=k), all_scores, all_targets)
        assert ours[f"R@{k}"] == pytest.approx(hit_rate)


def test_torchmetrics_map_at_k_divides_by_hits_found() -> None:
    """Documented difference: torchmetrics' MAP@k is not ConCon-Chi's AP@k."""
    scores, ground_truth = _scores_with_ranks(10, [1, 7, 9])
    theirs = _torchmetrics(RetrievalMAP(top_k=5), [scores], [ground_truth])
    assert theirs == pytest.approx(1.0)  # one hit in the top 5, precision 1 at it
    assert query_metrics(scores, ground_truth)["AP@5"] == pytest.approx(1 / 3)


def test_mean_of_no_query_is_nan_not_zero() -> None:
    means = mean_metrics([])
    assert set(means) == set(MEAN_METRIC_KEYS)
    assert all(math.isnan(v) for v in means.values())


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="finite"):
        query_metrics(np.array([0.1, np.nan, 0.3]), [0])
    with pytest.raises(ValueError, match="empty"):
        query_metrics(np.array([0.1, 0.2]), [])
    with pytest.raises(ValueError, match=r"\[0, 2\)"):
        query_metrics(np.array([0.1, 0.2]), [2])
    with pytest.raises(ValueError, match="1-D"):
        query_metrics(np.zeros((2, 2)), [0])


def test_breakdowns_group_by_kind_arity_and_chimera() -> None:
    concepts = [
        Concept(0, "A", "c", "d", "r", chimeric=False),
        Concept(1, "B", "c", "d", "r", chimeric=True),
    ]
    queries = [
        Query(0, "* in a kitchen", (0,), ("recontextualization",), "k", ("a",), (), (0,)),
        Query(1, "* upside down", (1,), ("action",), "s", ("b",), (), (1,)),
        Query(2, "* next to *", (0, 1), ("interaction_concept", "action"), "s", ("c",), (), (2,)),
    ]
    rows = [
        {key: value for key in ("RR", "AP", "AP@1", "AP@5", "AP@10", "hit@1", "hit@5", "hit@10")}
        for value in (1.0, 0.5, 0.0)
    ]
    parts = breakdowns(rows, queries, concepts)
    assert parts["concepts"]["single"]["mAP"] == pytest.approx(0.75)
    assert parts["concepts"]["multi"]["mAP"] == pytest.approx(0.0)
    assert parts["concept_type"]["common"]["mAP"] == pytest.approx(1.0)
    assert parts["concept_type"]["chimeric"]["mAP"] == pytest.approx(0.25)
    assert parts["kind"]["action"]["queries"] == 2
    assert parts["kind"]["action"]["mAP"] == pytest.approx(0.25)
    with pytest.raises(ValueError, match="pair up"):
        breakdowns(rows[:2], queries, concepts)


def _query(row: int, text: str, concept_ids: tuple[int, ...], kinds: tuple[str, ...]) -> Query:
    return Query(row, text, concept_ids, kinds, "studio", (), (), (0,))


def test_recognition_f1_counts_concepts_and_contexts_per_class() -> None:
    from kdpe_gym.retrieval.metrics import recognition_f1

    concepts = [
        Concept(0, "A", "a toy", "a red toy", "a red toy robot", False),
        Concept(1, "B", "a toy", "a blue toy", "a blue toy bird", True),
    ]
    queries = [
        _query(0, "* in a kitchen", (0,), ("recontextualization",)),
        _query(1, "* on a beach", (1,), ("recontextualization",)),
        _query(2, "* next to *", (0, 1), ("interaction_concept",)),  # left out: two concepts
    ]
    pool_concepts = [frozenset({0}), frozenset({1}), frozenset({0, 1}), frozenset()]
    pool_contexts = [
        frozenset({"* in a kitchen"}),
        frozenset({"* on a beach"}),
        frozenset({"* next to *"}),
        frozenset(),
    ]
    # query 0 retrieves A (right), B (wrong concept, wrong context); query 1 retrieves a
    # negative (no concept) and the two-concept image (left out).
    retrieved = [(0, 1), (3, 2), (2,)]
    f1 = recognition_f1(queries, retrieved, pool_concepts, pool_contexts, concepts)
    # concept 0: tp 1, fp 0, fn 1 -> 2/3; concept 1: tp 0, fp 1, fn 1 -> 0
    assert f1["F1_concepts"] == pytest.approx((2 / 3 + 0.0) / 2)
    assert f1["F1_concepts_common"] == pytest.approx(2 / 3)
    assert f1["F1_concepts_chimeric"] == 0.0
    assert f1["F1_contexts"] == pytest.approx((2 / 3 + 0.0) / 2)
    with pytest.raises(ValueError, match="rankings"):
        recognition_f1(queries, retrieved[:2], pool_concepts, pool_contexts, concepts)


def test_paired_groups_are_fixed_kind_sets() -> None:
    from kdpe_gym.retrieval.metrics import PAIRED_GROUPS, paired_group_positions

    queries = [
        _query(0, "* in a kitchen", (0,), ("recontextualization",)),
        _query(1, "* upside down", (0,), ("action",)),
        _query(2, "* next to a mug", (0,), ("interaction_object",)),
        _query(3, "a sketch of *", (0,), ("rendition",)),
    ]
    groups = paired_group_positions(queries)
    assert list(groups) == list(PAIRED_GROUPS)
    assert groups["all"] == [0, 1, 2, 3]
    assert groups["context-heavy"] == [0, 1, 2]
    assert groups["interaction"] == [2] and groups["action"] == [1]
