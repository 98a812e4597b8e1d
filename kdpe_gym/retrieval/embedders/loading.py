"""One entry point from an embedder spec (what ``--embedder`` / a method's artifact holds) to an
:class:`~kdpe_gym.retrieval.embedders.protocol.Embedder`.

Specs:

- ``PATH``: a compact-embedder checkpoint folder written by ``kdpe-gym train-embedder``;
- ``open_clip:MODEL:PATH``: an open_clip architecture with local weights (never downloaded).
"""

from __future__ import annotations

from pathlib import Path

import torch

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders.open_clip_adapter import SPEC_PREFIX, parse_open_clip_spec
from kdpe_gym.retrieval.embedders.protocol import Embedder


def load_embedder(spec: str | Path, device: str | torch.device = "cpu") -> Embedder:
    """The frozen embedder named by ``spec`` (a checkpoint folder or ``open_clip:MODEL:PATH``)."""
    if spec is None or str(spec) == "":
        raise InputError(
            "no embedder given: pass a checkpoint folder from `kdpe-gym train-embedder` or "
            "open_clip:MODEL:/path/to/weights"
        )
    text = str(spec)
    if text.startswith(SPEC_PREFIX):
        from kdpe_gym.retrieval.embedders.open_clip_adapter import OpenClipEmbedder

        model_name, weights = parse_open_clip_spec(text)
        return OpenClipEmbedder(model_name, weights, device=device)
    from kdpe_gym.retrieval.embedders.checkpoints import load_compact_embedder

    return load_compact_embedder(Path(text), device=device)
