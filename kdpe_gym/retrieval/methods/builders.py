"""Builders of the retrieval methods for the benchmark's method registry (``module:function``).

Each takes an :class:`~kdpe_gym.contracts.agent.AgentContext` whose ``artifact`` is the embedder
spec (a ``kdpe-gym train-embedder`` checkpoint folder or ``open_clip:MODEL:PATH``; when the
artifact is empty, ``options["embedder"]``) and reads from ``options``: ``device`` (default
``"cpu"``), ``alpha`` (``image-text``, default 0.5), ``token_steps`` / ``token_lr`` /
``token_manifold_weight`` (``token``), ``mappings`` (``pic2word`` / ``searle`` / ``palavra``:
a folder holding one mapping folder per style; default ``EMBEDDER/mappings``),
``refine_steps`` (``palavra``) and ``progress``. The
number of shots is the env's (``gym.make(..., shots=k)``); a method uses whatever support the
observation carries.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from kdpe_gym.contracts.agent import AgentContext
from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.methods.agents import (
    ConceptTokenMethod,
    ImageTextMethod,
    MappedTokenMethod,
    MeanImageMethod,
    TextDescriptionMethod,
)
from kdpe_gym.retrieval.methods.concept_tokens import TokenConfig
from kdpe_gym.retrieval.methods.mapping import (
    RefineConfig,
    default_mapping_dir,
    load_mapping,
)
from kdpe_gym.retrieval.methods.resources import shared_embedder


def _common(context: AgentContext) -> dict[str, Any]:
    spec = context.artifact or context.options.get("embedder")
    if not spec:
        raise InputError(
            f"method {context.method!r} needs an embedder (the artifact, or the option "
            "embedder=SPEC): a checkpoint folder from `kdpe-gym train-embedder` or "
            "open_clip:MODEL:/path/to/weights"
        )
    device = str(context.options.get("device") or "cpu")
    return {
        "embedder": shared_embedder(str(spec), device),
        "embedder_key": str(spec),
        "device": device,
        "progress": bool(context.options.get("progress", False)),
    }


def build_text_coarse(context: AgentContext) -> TextDescriptionMethod:
    """``text-coarse``: the concept replaced by its coarse description."""
    return TextDescriptionMethod(level="coarse", **_common(context))


def build_text_discriminative(context: AgentContext) -> TextDescriptionMethod:
    """``text-discriminative``: the concept replaced by its discriminative description."""
    return TextDescriptionMethod(level="discriminative", **_common(context))


def build_text_rich(context: AgentContext) -> TextDescriptionMethod:
    """``text-rich``: the concept replaced by its rich description."""
    return TextDescriptionMethod(level="rich", **_common(context))


def build_image(context: AgentContext) -> MeanImageMethod:
    """``image``: the mean support-image embedding of the query's concepts."""
    return MeanImageMethod(**_common(context))


def build_image_text(context: AgentContext) -> ImageTextMethod:
    """``image-text``: image and context-text embeddings mixed with ``options["alpha"]``."""
    alpha = context.options.get("alpha")
    return ImageTextMethod(alpha=0.5 if alpha is None else float(alpha), **_common(context))


def build_token(context: AgentContext) -> ConceptTokenMethod:
    """``token``: a learned pseudo-token per concept, inserted at the query's ``*``s."""
    defaults = TokenConfig()
    options = context.options

    def option(name: str, default: float) -> float:
        value = options.get(name)
        return default if value is None else value

    config = TokenConfig(
        steps=int(option("token_steps", defaults.steps)),
        lr=float(option("token_lr", defaults.lr)),
        manifold_weight=float(option("token_manifold_weight", defaults.manifold_weight)),
    )
    return ConceptTokenMethod(config=config, **_common(context))


def _mapped(context: AgentContext, style: str) -> MappedTokenMethod:
    common = _common(context)
    spec = common["embedder_key"]
    root = context.options.get("mappings")
    folder = Path(root) / style if root else default_mapping_dir(spec, style)
    if not root and spec.startswith("open_clip:"):
        raise InputError(
            f"method {style!r} with an open_clip embedder needs --option mappings=DIR (the "
            f"folder holding {style}/ from `kdpe-gym train-mapping`)"
        )
    mapping = load_mapping(folder, common["embedder"])
    steps = context.options.get("refine_steps")
    refine = RefineConfig() if steps is None else RefineConfig(steps=int(steps))
    return MappedTokenMethod(mapping=mapping, refine=refine, **common)


def build_pic2word(context: AgentContext) -> MappedTokenMethod:
    """``pic2word``: the mean over the k shots of a trained image-to-token map."""
    return _mapped(context, "pic2word")


def build_searle(context: AgentContext) -> MappedTokenMethod:
    """``searle``: Pic2Word's map trained with SEARLE's word-likeness regulariser."""
    return _mapped(context, "searle")


def build_palavra(context: AgentContext) -> MappedTokenMethod:
    """``palavra``: a set network's token, refined on the concept's own k images."""
    return _mapped(context, "palavra")
