"""The one interface every retrieval method sees: a dual (image, text) encoder.

A personalization method needs three things from a vision-language model: image embeddings,
text embeddings in the same space (both L2-normalised, so a dot product is a cosine), and a way
to run the text tower on *edited token embeddings*, so that a learned pseudo-token can stand in
the query where the concept's ``*`` is (textual inversion). :class:`Embedder` names exactly
that; :class:`~kdpe_gym.retrieval.embedders.compact.CompactEmbedder` (the package's own model)
and :class:`~kdpe_gym.retrieval.embedders.open_clip_adapter.OpenClipEmbedder` (a user's local
open_clip weights) implement it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from kdpe_gym.retrieval.embedders.tokenizer import PromptTokenizer


@runtime_checkable
class Embedder(Protocol):
    """A frozen image/text encoder with access to its text tower's token embeddings.

    Attributes:
        embed_dim: size of the joint embedding space.
        token_width: size of one row of the token-embedding table.
        tokenizer: turns prompts into token ids; ``tokenizer.placeholder_id`` is the id of ``*``.
        device: where the model lives; tensors given to it must be there.
    """

    embed_dim: int
    token_width: int
    tokenizer: PromptTokenizer
    device: torch.device

    def encode_images(self, images: Sequence[np.ndarray]) -> torch.Tensor:
        """``(n, embed_dim)`` L2-normalised float32 embeddings (on CPU) of H×W×3 uint8 images."""
        ...

    def encode_texts(self, texts: Sequence[str]) -> torch.Tensor:
        """``(n, embed_dim)`` L2-normalised float32 embeddings (on CPU) of ``texts``."""
        ...

    def token_embedding_table(self) -> torch.Tensor:
        """The text tower's ``(vocabulary, token_width)`` token-embedding weights (read-only)."""
        ...

    def vocabulary_ids(self) -> torch.Tensor:
        """Ids of the rows of :meth:`token_embedding_table` the model has learned.

        The manifold a learned pseudo-token is regularised towards: every id for a model trained
        on a large corpus (open_clip), the ids seen in the training captions for the compact
        model (its other rows are still at their random initialisation).
        """
        ...

    def encode_token_embeddings(
        self, token_ids: torch.Tensor, token_embeddings: torch.Tensor
    ) -> torch.Tensor:
        """Run the text tower from given token embeddings; differentiable, L2-normalised.

        Args:
            token_ids: ``(n, context_length)`` ids from :attr:`tokenizer` (they fix the pooled
                end-of-text position).
            token_embeddings: ``(n, context_length, token_width)``, normally
                ``token_embedding_table()[token_ids]`` with some rows (the ``*`` positions)
                replaced by learned vectors.

        Returns:
            ``(n, embed_dim)`` on :attr:`device`, with gradients flowing to ``token_embeddings``.
        """
        ...
