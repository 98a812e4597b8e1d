"""The package's own embedder: a trained :class:`CompactDualEncoder` behind the :class:`Embedder`
interface (frozen, batched, L2-normalised outputs on CPU)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from kdpe_gym.retrieval.embedders.model import CompactDualEncoder
from kdpe_gym.retrieval.embedders.preprocessing import images_to_tensor
from kdpe_gym.retrieval.embedders.tokenizer import PromptTokenizer


class CompactEmbedder:
    """A frozen compact dual encoder.

    Args:
        model: the trained model (it is put in eval mode and its parameters frozen).
        vocabulary_ids: ids of the tokens seen in the training captions (see
            :meth:`vocabulary_ids`); ``None`` means every id.
        device: where to run it.
        batch_size: images or texts per forward pass.
    """

    def __init__(
        self,
        model: CompactDualEncoder,
        vocabulary_ids: torch.Tensor | None = None,
        device: str | torch.device = "cpu",
        batch_size: int = 64,
    ) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be positive, got {batch_size}")
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        for parameter in self.model.parameters():
            parameter.requires_grad_(False)
        self.config = model.config
        self.embed_dim = model.config.embed_dim
        self.token_width = model.config.text_width
        self.tokenizer = PromptTokenizer(model.config.context_length)
        self.batch_size = batch_size
        if vocabulary_ids is None:
            vocabulary_ids = torch.arange(model.config.vocab_size)
        self._vocabulary_ids = vocabulary_ids.to(torch.long).cpu()

    def encode_images(self, images: Sequence[np.ndarray]) -> torch.Tensor:
        """``(n, embed_dim)`` L2-normalised embeddings of H×W×3 uint8 images."""
        chunks = [torch.zeros((0, self.embed_dim))]
        with torch.inference_mode():
            for start in range(0, len(images), self.batch_size):
                batch = images_to_tensor(
                    images[start : start + self.batch_size], self.config.image_size
                )
                chunks.append(self.model.encode_images(batch.to(self.device)).float().cpu())
        return torch.cat(chunks)

    def encode_texts(self, texts: Sequence[str]) -> torch.Tensor:
        """``(n, embed_dim)`` L2-normalised embeddings of ``texts``."""
        token_ids = self.tokenizer.tokenize(texts)
        chunks = [torch.zeros((0, self.embed_dim))]
        with torch.inference_mode():
            for start in range(0, len(token_ids), self.batch_size):
                batch = token_ids[start : start + self.batch_size].to(self.device)
                chunks.append(self.model.encode_token_ids(batch).float().cpu())
        return torch.cat(chunks)

    def token_embedding_table(self) -> torch.Tensor:
        """The ``(vocab_size, text_width)`` token-embedding weights."""
        return self.model.text.token_embedding.weight.detach()

    def vocabulary_ids(self) -> torch.Tensor:
        """Ids of the tokens seen in training (their rows are the learned manifold)."""
        return self._vocabulary_ids

    def encode_token_embeddings(
        self, token_ids: torch.Tensor, token_embeddings: torch.Tensor
    ) -> torch.Tensor:
        """Differentiable, L2-normalised text embeddings from token embeddings."""
        features = self.model.text.forward_embeddings(
            token_ids.to(self.device), token_embeddings.to(self.device)
        )
        return torch.nn.functional.normalize(features, dim=-1)
