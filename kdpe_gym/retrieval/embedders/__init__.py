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

from kdpe_gym.lazy_exports import lazy_exports

# Lazy exports: ``kdpe-gym --help`` imports the command module, which must not pay for torch and
# open_clip.
_M = "kdpe_gym.retrieval.embedders."
_EXPORTS: dict[str, str] = {
    "PRESETS": _M + "presets",
    "EmbedderPreset": _M + "presets",
    "get_preset": _M + "presets",
    "Embedder": _M + "protocol",
    "load_embedder": _M + "loading",
    "CaptionedImages": _M + "training",
    "train_embedder": _M + "training",
}
"""Public name -> the module defining it."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
