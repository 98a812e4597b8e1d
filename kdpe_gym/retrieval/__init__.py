"""Personalized text-to-image retrieval (ConCon-Chi style): datasets, metrics, synthetic data.

API note (stable; the embedders and methods build on it)
========================================================

Datasets (``kdpe_gym.retrieval.datasets``)
  ``load_conconchi(root, split="test", support_split="train") -> ConConChiDataset`` reads a
  folder in ConCon-Chi's layout (``ROOT/data/annotations/<split>.json``,
  ``ROOT/data/images/<file>``), validated whole first (``InputError`` naming file and row).

  - ``dataset.concepts``: ``tuple[Concept]``; ``Concept(id, name, coarse, discriminative,
    rich, chimeric)``, ``concept.description("coarse" | "discriminative" | "rich")``.
  - ``dataset.support[concept_id]``: that concept's support image file names (train split);
    ``dataset.support_paths(concept_id)`` their paths.
  - ``dataset.queries``: ``tuple[Query]``; ``Query(row, text, concept_ids, kinds, env, gts,
    additional_gts, ground_truth)``: ``text`` has one ``*`` per concept, in the order of
    ``concept_ids``; ``kinds`` is a tuple of context kinds; ``ground_truth`` are sorted pool
    indices; ``query.is_multi_concept``.
  - ``dataset.pool_files`` / ``dataset.pool_paths``: the pool, in score order.
  - ``ImagePool(dataset)``: lazy ``Sequence[np.ndarray]`` (H×W×3 uint8 RGB), ``.files``,
    ``.paths``, ``.identity`` (cache key), ``.load(i, size)``; ``load_image(path, size)``.
  - ``dataset_statistics(dataset)``: thesis Table 7.1's numbers.

Metrics (``kdpe_gym.retrieval.metrics``)
  ``query_metrics(scores, ground_truth)`` → ``{"RR", "AP", "AP@1", "AP@5", "AP@10",
  "hit@1", "hit@5", "hit@10"}``; ``mean_metrics(rows)`` → ``{"mRR", "mAP", "mAP@k", "R@k"}``;
  ``breakdowns(rows, queries, concepts)``; pessimistic ties (see the module).

The env (``kdpe_gym.retrieval.env.PersonalizedRetrievalEnv``, id
``kdpe_gym/PersonalizedRetrieval-v0``)
  ``gym.make(id, root=None | PATH, split="test", shots=5, seed=0, ...)``; one episode = one
  evaluation of a method over every query of the split.

  - ``reset(seed)`` → ``obs, info``. ``info["pool"]`` is the split's :class:`ImagePool` (the
    same object at every reset: embed it once, key caches by ``pool.identity``);
    ``info["concepts"]`` the concept records; ``info["support_files"]`` /
    ``info["support_paths"]`` the k drawn support images per concept (``tuple`` per concept
    id); ``info["num_queries"]``, ``info["pool_size"]``, ``info["shots"]``.
  - Observation (``Dict``): ``"query"`` ``Text`` (the query with ``*``; charset
    ``QUERY_CHARSET`` = ASCII letters, digits, space and ``*'",.-_:;!?()&/+#``, plus any other
    character the dataset's texts use; max length ``QUERY_MAX_LENGTH`` = 256 or the longest
    text); ``"concept_ids"`` ``Box(int64, (max_concepts,))``, the ids of the ``*``s padded
    with −1; ``"kind"`` ``Text`` (the query's kinds joined by ``","``);
    ``"support_images"`` ``Box(uint8, (num_concepts, shots, S, S, 3))``: the drawn support
    images, shorter side resized to ``S = image_size`` (default 224) and centre-cropped,
    drawn at reset; every observation carries a copy of the same images (read them once).
    ``text_encoding="codes"`` turns the two texts into ``Box(int64, (L,))`` character codes
    (``decode_text(codes, env.unwrapped.charset)``) for stable-baselines3.
  - Action: ``Box(float32, (pool_size,))``, one score per pool image in ``pool.files`` order
    (any finite value; only the order counts). Wrong length or NaN/inf raises ``ValueError``.
  - ``step`` → reward = the query's AP; ``info`` has ``RR, AP, AP@k, hit@k`` of the answered
    query, and on the last step (``truncated=True``) ``mRR, mAP, mAP@k, R@k``, ``queries`` and
    ``breakdown``.
  - Privileged (oracles, tests): ``env.unwrapped.pool_files``,
    ``env.unwrapped.current_ground_truth()``, ``env.unwrapped.current_query``,
    ``env.unwrapped.dataset``.

Synthetic data (``kdpe_gym.retrieval.synthetic``)
  ``generate_dataset(out, SyntheticConfig(...), resume=..., overwrite=..., progress=...)``
  writes a dataset in the layout above (``kdpe-gym retrieval-data --out DIR``), and, unless
  ``training_pairs=0``, a pre-training set ``DIR/training_pairs/`` (concepts unlike the test
  ones, in the test contexts but eight held out). ``load_training_pairs(DIR)`` reads it:
  ``ImageCaptionPair(path, caption, concepts, context, kind, scene, flippable)``;
  ``default_dataset_root()`` (``$KDPE_GYM_RETRIEVAL_ROOT`` or
  ``~/.cache/kdpe_gym/retrieval/synthetic-v0``) and ``ensure_default_dataset()`` (generate it
  there when absent) locate the default one.
"""

from __future__ import annotations

from kdpe_gym.lazy_exports import lazy_exports

_M = "kdpe_gym.retrieval."
_EXPORTS: dict[str, str] = {
    "oracle_ceiling": _M + "ceilings",
    **dict.fromkeys(
        (
            "Concept",
            "ConConChiDataset",
            "DatasetStatistics",
            "ImagePool",
            "Query",
            "dataset_statistics",
            "load_conconchi",
            "load_image",
        ),
        _M + "datasets",
    ),
    **dict.fromkeys(("Embedder", "load_embedder", "train_embedder"), _M + "embedders"),
    **dict.fromkeys(("PersonalizedRetrievalEnv", "decode_text", "encode_text"), _M + "env"),
    **dict.fromkeys(
        ("breakdowns", "ground_truth_ranks", "mean_metrics", "query_metrics"), _M + "metrics"
    ),
    **dict.fromkeys(("RECORD_INFO_KEYS", "report_markdown", "report_plots"), _M + "report"),
    **dict.fromkeys(
        ("SyntheticConfig", "generate_dataset", "load_training_pairs"), _M + "synthetic"
    ),
}
"""Public name -> the module defining it."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
