"""The personalization methods as agents of ``kdpe_gym/PersonalizedRetrieval-v0``.

Every method follows the same episode (the env's API is documented in
:mod:`kdpe_gym.retrieval`): ``reset(seed, info)`` takes the pool (``info["pool"]``, embedded
once per embedder and pool) and the concept records (``info["concepts"]``, for the
descriptions); the first ``act(obs)`` embeds the episode's support images
(``obs["support_images"]``, ``(concepts, k, S, S, 3)``, drawn by the env at reset) and lets the
method prepare (learn its tokens); every ``act(obs)`` turns the query into one embedding ``q``
and returns ``pool_embeddings @ q`` (float32, one score per pool image).

Query embeddings, with ``proto(c)`` the normalised mean of concept ``c``'s L2-normalised
support embeddings and ``norm`` L2 normalisation:

- :class:`TextDescriptionMethod` (``text-coarse`` / ``-discriminative`` / ``-rich``, k = 0):
  the text embedding of the query with each ``*`` replaced by that concept's description.
- :class:`MeanImageMethod` (``image``): ``norm(mean_c proto(c))`` over the query's concepts.
- :class:`ImageTextMethod` (``image-text``): ``norm((1 − α)·image + α·text(context))``, the
  context being the query without its ``*``s (α = 0.5; the α sweep varies it, thesis ch. 7).
- :class:`ConceptTokenMethod` (``token``): the query with each ``*`` replaced by the concept's
  learned token (:mod:`kdpe_gym.retrieval.methods.concept_tokens`). Its tokens are learned
  jointly for the episode's concepts, each one's support images the others' negatives: this is
  the package's own variant, not one of the thesis' methods.
- :class:`MappedTokenMethod` (``pic2word``, ``searle``, ``palavra``): the query with each ``*``
  replaced by a token a mapping network trained once on the pre-training images makes from the
  concept's k support images alone (:mod:`kdpe_gym.retrieval.methods.mapping`): the mean of
  the per-image tokens (Pic2Word, SEARLE) or the set network's token refined on the concept's
  own images against its coarse class (PALAVRA).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from kdpe_gym.contracts.agent import SB3Predict
from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders.protocol import Embedder
from kdpe_gym.retrieval.env import decode_text
from kdpe_gym.retrieval.methods.concept_tokens import (
    DEFAULT_TEMPLATES,
    TokenConfig,
    encode_with_tokens,
    learn_concept_tokens,
)
from kdpe_gym.retrieval.methods.mapping import RefineConfig, TrainedMapping, refine_token
from kdpe_gym.retrieval.methods.prompts import check_placeholders, context_only, substitute
from kdpe_gym.retrieval.methods.resources import embed_images_in_chunks, pool_embeddings


def query_concepts(observation: Mapping[str, Any]) -> tuple[int, ...]:
    """The concept ids of the observation's query (the env pads them with −1)."""
    ids = np.asarray(observation["concept_ids"]).reshape(-1)
    return tuple(int(i) for i in ids if i >= 0)


def query_text(observation: Mapping[str, Any], charset: str | None = None) -> str:
    """The observation's query text, decoded when the env runs ``text_encoding="codes"``
    (``charset`` from its reset info; ``None`` for the default ``Text`` observations)."""
    query = observation["query"]
    if charset is None:
        if not isinstance(query, str):
            raise InputError(
                "the query is character codes but the reset info names no charset: reset the "
                "method with the env's reset info"
            )
        return query
    return decode_text(np.asarray(query).reshape(-1), charset)


class RetrievalMethod(SB3Predict, ABC):
    """Shared episode logic; subclasses define :meth:`query_embedding` (and :meth:`prepare`).

    Args:
        embedder: the frozen embedder.
        embedder_key: the embedder's spec (cache key of the pool embeddings).
        device: the embedder's device (part of the cache key).
        progress: show a bar while the pool is embedded.
    """

    name = "retrieval-method"
    uses_support = True

    def __init__(
        self,
        embedder: Embedder,
        embedder_key: str = "",
        device: str = "cpu",
        progress: bool = False,
    ) -> None:
        self.embedder = embedder
        self.embedder_key = embedder_key or f"embedder-{id(embedder)}"
        self.device = device
        self.progress = progress
        self.pool: torch.Tensor | None = None
        self.concepts: tuple[Any, ...] = ()
        self.prototypes: torch.Tensor | None = None
        self.support_embeddings: torch.Tensor | None = None
        self._prepared = False
        self._stats: dict[str, float] = {}
        self._charset: str | None = None

    def reset(self, seed: int | None = None, info: Mapping[str, Any] | None = None) -> None:
        """Start an episode: embed (or reuse) the pool and read the concept records."""
        if info is None or "pool" not in info:
            raise InputError(
                f"{self.name}: reset needs the env's reset info (with 'pool' and 'concepts')"
            )
        started = time.perf_counter()
        self.pool = pool_embeddings(
            self.embedder_key, self.device, self.embedder, info["pool"], progress=self.progress
        )
        self.concepts = tuple(info.get("concepts", ()))
        self._charset = info.get("charset") if info.get("text_encoding") == "codes" else None
        self._prepared = False
        self._stats = {"pool_embedding_s": round(time.perf_counter() - started, 4)}

    def _prepare_episode(self, observation: Mapping[str, Any]) -> None:
        started = time.perf_counter()
        if self.uses_support:
            support = np.asarray(observation["support_images"])
            if support.ndim != 5:
                raise InputError(
                    f"{self.name}: support_images must be (concepts, k, H, W, 3), "
                    f"got {support.shape}"
                )
            count, shots = support.shape[:2]
            flat = embed_images_in_chunks(
                self.embedder, list(support.reshape(-1, *support.shape[2:]))
            )
            self.support_embeddings = flat.reshape(count, shots, -1)
            self.prototypes = F.normalize(self.support_embeddings.mean(dim=1), dim=-1)
        self.prepare()
        self._stats["prepare_s"] = round(time.perf_counter() - started, 4)
        self._prepared = True

    def prepare(self) -> None:
        """Per-episode work after the support is embedded (learning tokens); none by default."""

    @abstractmethod
    def query_embedding(self, text: str, concept_ids: tuple[int, ...]) -> torch.Tensor:
        """``(d,)`` embedding of the query ``text`` whose ``*``s are ``concept_ids``."""

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        """One float32 score per pool image for the observation's query."""
        if self.pool is None:
            raise InputError(f"{self.name}: call reset(seed, info) before act")
        if not self._prepared:
            self._prepare_episode(observation)
        text = query_text(observation, self._charset)
        concept_ids = query_concepts(observation)
        check_placeholders(text, concept_ids)
        query = self.query_embedding(text, concept_ids)
        return (self.pool @ query).numpy().astype(np.float32)

    def episode_stats(self) -> dict[str, float]:
        """Seconds spent embedding the pool and preparing (JSON-safe)."""
        return dict(self._stats)

    def concept_description(self, concept_id: int, level: str) -> str:
        """Concept ``concept_id``'s description at ``level`` (from the reset info's records)."""
        if not 0 <= concept_id < len(self.concepts):
            raise InputError(
                f"{self.name}: concept id {concept_id} is not among the {len(self.concepts)} "
                "concepts of the reset info"
            )
        return self.concepts[concept_id].description(level)


class TextDescriptionMethod(RetrievalMethod):
    """k = 0: the concept replaced by its ``coarse``, ``discriminative`` or ``rich`` description."""

    uses_support = False

    def __init__(self, embedder: Embedder, level: str, **kwargs: Any) -> None:
        super().__init__(embedder, **kwargs)
        self.level = level
        self.name = f"text-{level}"

    def query_embedding(self, text: str, concept_ids: tuple[int, ...]) -> torch.Tensor:
        described = substitute(text, [self.concept_description(c, self.level) for c in concept_ids])
        return self.embedder.encode_texts([described])[0]


class MeanImageMethod(RetrievalMethod):
    """The mean support-image embedding of the query's concepts (the context is ignored)."""

    name = "image"

    def image_part(self, concept_ids: tuple[int, ...]) -> torch.Tensor:
        """``norm(mean_c proto(c))`` over ``concept_ids``."""
        assert self.prototypes is not None
        return F.normalize(self.prototypes[list(concept_ids)].mean(dim=0), dim=-1)

    def query_embedding(self, text: str, concept_ids: tuple[int, ...]) -> torch.Tensor:
        return self.image_part(concept_ids)


class ImageTextMethod(MeanImageMethod):
    """``norm((1 − α)·image + α·text(context))``; ``alpha`` may be changed between episodes."""

    name = "image-text"

    def __init__(self, embedder: Embedder, alpha: float = 0.5, **kwargs: Any) -> None:
        super().__init__(embedder, **kwargs)
        if not 0.0 <= alpha <= 1.0:
            raise InputError(f"alpha must be in [0, 1], got {alpha}")
        self.alpha = alpha
        self._context_cache: dict[str, torch.Tensor] = {}

    def context_embedding(self, text: str) -> torch.Tensor:
        """Text embedding of the query's context (cached per text)."""
        context = context_only(text)
        if context not in self._context_cache:
            self._context_cache[context] = self.embedder.encode_texts([context])[0]
        return self._context_cache[context]

    def query_embedding(self, text: str, concept_ids: tuple[int, ...]) -> torch.Tensor:
        mix = (1.0 - self.alpha) * self.image_part(concept_ids)
        if self.alpha > 0:
            mix = mix + self.alpha * self.context_embedding(text)
        return F.normalize(mix, dim=-1)


class ConceptTokenMethod(RetrievalMethod):
    """A pseudo-token per concept learned from its support images, used inside the query."""

    name = "token"

    def __init__(
        self, embedder: Embedder, config: TokenConfig | None = None, **kwargs: Any
    ) -> None:
        super().__init__(embedder, **kwargs)
        self.config = config or TokenConfig()
        self.tokens: torch.Tensor | None = None

    def prepare(self) -> None:
        assert self.support_embeddings is not None
        count = self.support_embeddings.shape[0]
        init_texts: Sequence[str] | None = None
        if self.config.init == "coarse" and len(self.concepts) >= count:
            init_texts = [self.concepts[c].description("coarse") for c in range(count)]
        learned = learn_concept_tokens(
            self.embedder, self.support_embeddings, init_texts, self.config
        )
        self.tokens = learned.vectors
        self._stats["token_loss_start"] = round(learned.losses[0], 5)
        self._stats["token_loss_end"] = round(learned.losses[-1], 5)

    def query_embedding(self, text: str, concept_ids: tuple[int, ...]) -> torch.Tensor:
        assert self.tokens is not None
        return encode_with_tokens(self.embedder, text, concept_ids, self.tokens)


class MappedTokenMethod(RetrievalMethod):
    """A token per concept from a trained mapping network and the concept's k images only."""

    def __init__(
        self,
        embedder: Embedder,
        mapping: TrainedMapping,
        refine: RefineConfig | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(embedder, **kwargs)
        self.mapping = mapping
        self.name = mapping.config.style
        self.refine = refine or RefineConfig()
        self.tokens: torch.Tensor | None = None

    def prepare(self) -> None:
        assert self.support_embeddings is not None
        network = self.mapping.network
        with torch.no_grad():
            if self.name == "palavra":
                starts = network(self.support_embeddings.float())
            else:
                count, shots, dim = self.support_embeddings.shape
                per_image = network(self.support_embeddings.reshape(count * shots, dim).float())
                starts = per_image.reshape(count, shots, -1).mean(dim=1)
        if self.name != "palavra" or self.refine.steps == 0:
            self.tokens = starts
            return
        tokens = []
        for concept, start in enumerate(starts):
            coarse = (
                self.concepts[concept].description("coarse")
                if concept < len(self.concepts)
                else "an object"
            )
            tokens.append(
                refine_token(
                    self.embedder,
                    start,
                    self.support_embeddings[concept],
                    coarse,
                    DEFAULT_TEMPLATES,
                    self.refine,
                )
            )
        self.tokens = torch.stack(tokens)

    def query_embedding(self, text: str, concept_ids: tuple[int, ...]) -> torch.Tensor:
        assert self.tokens is not None
        return encode_with_tokens(self.embedder, text, concept_ids, self.tokens)
