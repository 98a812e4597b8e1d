"""``kdpe_gym/PersonalizedRetrieval-v0``: personalized text-to-image retrieval as a Gymnasium env.

One episode is one evaluation of a method on a split of a ConCon-Chi-layout dataset (the real
one, or the synthetic one of ``kdpe-gym retrieval-data``): learn each concept from its k
support images, then answer every query of the split by scoring the whole image pool.

Contract
--------
``gym.make("kdpe_gym/PersonalizedRetrieval-v0", root=None, split="test", shots=5, seed=0,
support_split="train", support_draw=None, query_order="shuffled", image_size=224,
text_encoding="text")``

- ``root=None`` uses the default synthetic dataset
  (:func:`kdpe_gym.retrieval.synthetic.default_dataset_root`: ``$KDPE_GYM_RETRIEVAL_ROOT`` or
  ``~/.cache/kdpe_gym/retrieval/synthetic-v0``), generating it there first if absent (minutes);
  a path reads that dataset (validated whole, ``InputError`` naming the row).
- ``reset(seed=s, options=None)``: draws the k = ``shots`` support images of every concept
  (seeded by ``s``) and the query order (``"shuffled"`` by ``s``, or ``"dataset"``: file
  order). ``support_draw=j`` (constructor or ``options={"support_draw": j}``) instead takes the
  j-th block of k images of a per-concept permutation fixed by the constructor's ``seed``: with
  k = 1 and j = 0..4 every image of a 5-image concept is used once (the thesis' mean ± std).
  ``options={"max_queries": n}`` evaluates only the first n queries of the order.
- Observation (``Dict``):

  * ``"query"``: ``Text(max_length=L, charset=C)``, the query text with one ``*`` per concept.
    ``C`` is :data:`QUERY_CHARSET` (ASCII letters, digits, space and ``*'",.-_:;!?()&/+#``)
    plus any other character the dataset's texts use; ``L`` is :data:`QUERY_MAX_LENGTH` (256)
    or the longest text if longer.
  * ``"concept_ids"``: ``Box(int64, (max_concepts,))``, the concept ids of the ``*``s in order,
    padded with −1.
  * ``"kind"``: ``Text`` (same charset), the query's context kinds joined with ``","``.
  * ``"support_images"``: ``Box(uint8, (num_concepts, shots, S, S, 3))``: the drawn support
    images, shorter side resized to S = ``image_size`` and centre-cropped, drawn and read at
    reset; every observation carries a copy (Gymnasium's rule that observations share no
    memory), so a method reads them from the first observation and may ignore the rest.

- ``text_encoding="codes"`` replaces the two ``Text`` spaces by ``Box(int64, (L,))`` arrays of
  character codes (1 + the index in the charset; 0 pads), decoded by :func:`decode_text`:
  stable-baselines3 (its ``check_env`` and policies) accepts only array observations, not
  ``Text``.
- Action: ``Box(float32, (pool_size,), bounds ±float32 max)``: one score per pool image, in
  ``pool.files`` order; higher is better, only the order counts, ties are pessimistic
  (:mod:`kdpe_gym.retrieval.metrics`). A wrong shape or a NaN/inf raises ``ValueError``.
- ``reset`` info: ``pool`` (:class:`~kdpe_gym.retrieval.datasets.ImagePool`, lazy, the same
  object at every reset: embed it once, cache by ``pool.identity``), ``concepts`` (records
  with the coarse/discriminative/rich descriptions), ``support_files`` and ``support_paths``
  (the drawn images per concept id), ``num_queries``, ``pool_size``, ``shots``,
  ``query_index`` (0).
- ``step(scores)``: reward = the answered query's AP; ``info`` has ``RR``, ``AP``, ``AP@k``,
  ``hit@k`` (k ∈ {1, 5, 10}), ``query_index``, ``query_row``, ``query_kinds``; the next
  observation is the next query. After the last query ``truncated=True`` (``terminated`` is
  always False: the split is not a goal), the observation repeats the last query, and
  ``info`` adds the aggregates ``mRR``, ``mAP``, ``mAP@k``, ``R@k``, ``queries``, flat
  breakdown scalars (``mAP_single``, ``mAP_multi``, ``mAP_chimeric``, ``mAP_common``,
  ``mAP_by_kind`` as a JSON string) and the nested ``breakdown``. Stepping after that raises
  ``RuntimeError``.
- Privileged access (oracles and tests): ``env.unwrapped.pool_files``,
  ``env.unwrapped.current_ground_truth()`` (pool indices), ``env.unwrapped.current_query``,
  ``env.unwrapped.dataset``.
"""

from __future__ import annotations

import json
import string
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.ceilings import pool_annotations
from kdpe_gym.retrieval.datasets import (
    ConConChiDataset,
    ImagePool,
    Query,
    load_conconchi,
    load_image,
)
from kdpe_gym.retrieval.metrics import (
    breakdowns,
    mean_metrics,
    paired_group_positions,
    query_metrics,
    recognition_f1,
    top_retrieved,
)
from kdpe_gym.retrieval.synthetic.generator import read_manifest

QUERY_CHARSET: str = string.ascii_letters + string.digits + " *'\",.-_:;!?()&/+#"
"""Characters of the ``query`` and ``kind`` Text spaces (plus those a dataset adds)."""

QUERY_MAX_LENGTH = 256
"""Maximum length of the ``query`` and ``kind`` texts (raised to the dataset's longest text)."""

QUERY_ORDERS = ("shuffled", "dataset")
TEXT_ENCODINGS = ("text", "codes")
_SCORE_BOUND = float(np.finfo(np.float32).max)


class PersonalizedRetrievalEnv(gym.Env[dict[str, Any], np.ndarray]):
    """Evaluate a personalized retrieval method over a split, one query per step.

    See the module docstring for the observation, action and info contract.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        root: str | Path | None = None,
        split: str = "test",
        shots: int = 5,
        seed: int = 0,
        support_split: str = "train",
        support_draw: int | None = None,
        query_order: str = "shuffled",
        image_size: int = 224,
        text_encoding: str = "text",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise InputError("PersonalizedRetrieval-v0 has no render modes; pass render_mode=None")
        if query_order not in QUERY_ORDERS:
            raise InputError(f"query_order must be one of {QUERY_ORDERS}, got {query_order!r}")
        if text_encoding not in TEXT_ENCODINGS:
            raise InputError(
                f"text_encoding must be one of {TEXT_ENCODINGS}, got {text_encoding!r}"
            )
        self.text_encoding = text_encoding
        if image_size < 8:
            raise InputError(f"image_size must be >= 8 pixels, got {image_size}")
        if root is None:
            from kdpe_gym.retrieval.synthetic import ensure_default_dataset

            root = ensure_default_dataset()
        self.dataset: ConConChiDataset = load_conconchi(root, split, support_split)
        smallest = min(len(files) for files in self.dataset.support)
        if not 1 <= shots <= smallest:
            raise InputError(
                f"shots must lie in [1, {smallest}] (the fewest support images of a concept), "
                f"got {shots}"
            )
        self.shots = shots
        self.image_size = image_size
        self.query_order = query_order
        self.support_draw = support_draw
        self.pool = ImagePool(self.dataset)
        # What each pool image shows, and the contexts pre-training never showed: fixed per
        # dataset, read once for every episode's recognition F1 and seen/held-out split.
        self._pool_concepts, self._pool_contexts = pool_annotations(self.dataset)
        self._held_out = self._held_out_contexts()
        self.pool_files: tuple[str, ...] = self.dataset.pool_files
        permutation_rng = np.random.default_rng(seed)
        self._support_permutations = tuple(
            tuple(int(i) for i in permutation_rng.permutation(len(files)))
            for files in self.dataset.support
        )
        texts = [q.text for q in self.dataset.queries] + [
            ",".join(q.kinds) for q in self.dataset.queries
        ]
        extra = sorted({ch for text in texts for ch in text} - set(QUERY_CHARSET))
        self.charset = QUERY_CHARSET + "".join(extra)
        self.max_text_length = max(QUERY_MAX_LENGTH, *(len(text) for text in texts))
        concepts = len(self.dataset.concepts)
        self.max_concepts = max(1, self.dataset.max_concepts)
        if text_encoding == "text":
            text_space: spaces.Space = spaces.Text(self.max_text_length, charset=self.charset)
        else:
            text_space = spaces.Box(
                0, len(self.charset), shape=(self.max_text_length,), dtype=np.int64
            )
        self.observation_space = spaces.Dict(
            {
                "query": text_space,
                "concept_ids": spaces.Box(
                    -1, concepts - 1, shape=(self.max_concepts,), dtype=np.int64
                ),
                "kind": text_space,
                "support_images": spaces.Box(
                    0, 255, shape=(concepts, shots, image_size, image_size, 3), dtype=np.uint8
                ),
            }
        )
        self.action_space = spaces.Box(
            -_SCORE_BOUND, _SCORE_BOUND, shape=(len(self.pool_files),), dtype=np.float32
        )
        self._order: list[int] = []
        self._position = 0
        self._results: list[dict[str, float]] = []
        self._retrieved: list[tuple[int, ...]] = []
        self._support_images = np.zeros(self.observation_space["support_images"].shape, np.uint8)
        self._support_files: tuple[tuple[str, ...], ...] = ()
        self._done = True

    # -- privileged access -------------------------------------------------------------------

    @property
    def current_query(self) -> Query:
        """The query the next ``step`` answers (privileged)."""
        if not self._order:
            raise RuntimeError("call reset() first")
        index = self._order[min(self._position, len(self._order) - 1)]
        return self.dataset.queries[index]

    def current_ground_truth(self) -> tuple[int, ...]:
        """Pool indices of the current query's ground truth (privileged: oracles, tests)."""
        return self.current_query.ground_truth

    # -- gymnasium API -----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Draw the support images and the query order; return the first query."""
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"support_draw", "max_queries"}
        if unknown:
            raise InputError(
                f"unknown reset options {sorted(unknown)}; use support_draw, max_queries"
            )
        draw = options.get("support_draw", self.support_draw)
        self._support_files = self._draw_support(draw)
        self._support_images = np.zeros(self.observation_space["support_images"].shape, np.uint8)
        for concept_id, files in enumerate(self._support_files):
            for shot, name in enumerate(files):
                self._support_images[concept_id, shot] = load_image(
                    self.dataset.image_path(name), self.image_size
                )
        count = len(self.dataset.queries)
        if self.query_order == "shuffled":
            self._order = [int(i) for i in self.np_random.permutation(count)]
        else:
            self._order = list(range(count))
        max_queries = options.get("max_queries")
        if max_queries is not None:
            if int(max_queries) < 1:
                raise InputError(f"max_queries must be >= 1, got {max_queries}")
            self._order = self._order[: int(max_queries)]
        self._position = 0
        self._results = []
        self._retrieved = []
        self._done = False
        info = {
            "pool": self.pool,
            "pool_size": len(self.pool_files),
            "concepts": self.dataset.concepts,
            "support_files": self._support_files,
            "support_paths": tuple(
                tuple(self.dataset.image_path(name) for name in files)
                for files in self._support_files
            ),
            "num_queries": len(self._order),
            "shots": self.shots,
            "text_encoding": self.text_encoding,
            "charset": self.charset,
            "query_index": 0,
        }
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Score the current query's ranking; move to the next query."""
        if self._done:
            raise RuntimeError("the episode is over (every query was answered): call reset()")
        scores = np.asarray(action)
        if scores.shape != (len(self.pool_files),):
            raise ValueError(
                f"action must hold one score per pool image: shape ({len(self.pool_files)},), "
                f"got {scores.shape}"
            )
        if not np.issubdtype(scores.dtype, np.number):
            raise ValueError(f"action must be numeric scores, got dtype {scores.dtype}")
        if not np.all(np.isfinite(scores)):
            bad = int(np.flatnonzero(~np.isfinite(scores))[0])
            raise ValueError(f"action must be finite: score {bad} is {scores[bad]}")
        query = self.current_query
        metrics = query_metrics(scores, query.ground_truth)
        self._results.append(metrics)
        self._retrieved.append(top_retrieved(scores, len(query.ground_truth)))
        info: dict[str, Any] = {
            **metrics,
            "query_index": self._position,
            "query_row": query.row,
            "query_kinds": ",".join(query.kinds),
        }
        self._position += 1
        truncated = self._position >= len(self._order)
        if truncated:
            self._done = True
            info.update(self._final_info())
        return self._observation(), float(metrics["AP"]), False, truncated, info

    # -- helpers -----------------------------------------------------------------------------

    def _draw_support(self, draw: int | None) -> tuple[tuple[str, ...], ...]:
        chosen = []
        for files, permutation in zip(
            self.dataset.support, self._support_permutations, strict=True
        ):
            if draw is None:
                picks = self.np_random.choice(len(files), self.shots, replace=False)
            else:
                if int(draw) < 0:
                    raise InputError(f"support_draw must be >= 0, got {draw}")
                start = int(draw) * self.shots
                picks = [permutation[(start + i) % len(files)] for i in range(self.shots)]
            chosen.append(tuple(files[int(i)] for i in picks))
        return tuple(chosen)

    def _observation(self) -> dict[str, Any]:
        query = self.current_query
        ids = np.full(self.max_concepts, -1, dtype=np.int64)
        ids[: len(query.concept_ids)] = query.concept_ids
        return {
            "query": self._encode(query.text),
            "concept_ids": ids,
            "kind": self._encode(",".join(query.kinds)),
            # Gymnasium's contract: no two observations share memory (a copy, ≈ 15 MB and a
            # few ms at 20 concepts × 5 shots × 224²).
            "support_images": self._support_images.copy(),
        }

    def _encode(self, text: str) -> str | np.ndarray:
        if self.text_encoding == "text":
            return text
        return encode_text(text, self.charset, self.max_text_length)

    def _final_info(self) -> dict[str, Any]:
        answered = [self.dataset.queries[i] for i in self._order[: len(self._results)]]
        means = mean_metrics(self._results)
        parts = breakdowns(self._results, answered, self.dataset.concepts)
        flat: dict[str, Any] = {}
        for axis, name in (("concepts", "single"), ("concepts", "multi"),
                           ("concept_type", "chimeric"), ("concept_type", "common")):  # fmt: skip
            group = parts[axis].get(name)
            flat[f"mAP_{name}"] = float(group["mAP"]) if group else float("nan")
        flat["mAP_by_kind"] = json.dumps(
            {kind: round(float(values["mAP"]), 6) for kind, values in parts["kind"].items()},
            sort_keys=True,
        )
        held_out = self._held_out
        for name, keep in (("seen", False), ("held_out", True)):
            values = [
                r["AP"]
                for r, q in zip(self._results, answered, strict=True)
                if held_out is not None and (q.text in held_out) == keep
            ]
            flat[f"mAP_{name}_context"] = float(np.mean(values)) if values else float("nan")
        flat.update(
            recognition_f1(
                answered,
                self._retrieved,
                self._pool_concepts,
                self._pool_contexts,
                self.dataset.concepts,
            )
        )
        by_row = sorted(range(len(answered)), key=lambda i: answered[i].row)
        ordered = [answered[i] for i in by_row]
        flat["AP_per_query"] = json.dumps([round(self._results[i]["AP"], 6) for i in by_row])
        flat["query_groups"] = json.dumps(paired_group_positions(ordered))
        return {**means, "queries": len(self._results), **flat, "breakdown": parts}

    def _held_out_contexts(self) -> frozenset[str] | None:
        """Labels of the contexts the dataset's pre-training set never shows (a synthetic
        dataset's manifest names them), or ``None`` when the dataset declares none."""
        manifest = read_manifest(self.dataset.root)
        if manifest is None or "held_out_contexts" not in manifest:
            return None
        return frozenset(manifest["held_out_contexts"])


def encode_text(text: str, charset: str, length: int) -> np.ndarray:
    """Character codes of ``text`` (1 + index in ``charset``), zero-padded to ``length``."""
    index = {ch: i + 1 for i, ch in enumerate(charset)}
    if len(text) > length:
        raise ValueError(f"text of {len(text)} characters exceeds the length {length}")
    codes = np.zeros(length, dtype=np.int64)
    try:
        codes[: len(text)] = [index[ch] for ch in text]
    except KeyError as exc:
        raise ValueError(f"character {exc.args[0]!r} is not in the charset") from exc
    return codes


def decode_text(codes: np.ndarray, charset: str) -> str:
    """The text of a ``text_encoding="codes"`` observation (inverse of :func:`encode_text`)."""
    return "".join(charset[int(code) - 1] for code in np.asarray(codes) if code > 0)
