"""Image/text embedders for personalized retrieval: the protocol, the package's own compact
dual encoder (trained offline by ``kdpe-gym train-embedder``) and an open_clip adapter.

- :class:`Embedder` (:mod:`.protocol`): ``encode_images``, ``encode_texts`` (L2-normalised),
  ``token_embedding_table``, ``vocabulary_ids`` and ``encode_token_embeddings`` for learned
  tokens at the ``*`` positions of a prompt tokenised by ``embedder.tokenizer``.
- :func:`load_embedder` (:mod:`.loading`): a checkpoint folder or ``open_clip:MODEL:PATH``.
- :func:`train_embedder` (:mod:`.training`) with :data:`PRESETS` (:mod:`.presets`); the
  checkpoint format is documented in :mod:`.checkpoints`.
"""

from __future__ import annotations

import importlib
from typing import Any

# Lazy exports: ``kdpe-gym --help`` imports the command module, which must not pay for torch and
# open_clip.
_EXPORTS = {
    "PRESETS": "presets",
    "EmbedderPreset": "presets",
    "get_preset": "presets",
    "Embedder": "protocol",
    "load_embedder": "loading",
    "CaptionedImages": "training",
    "train_embedder": "training",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
