"""Prompts to token ids with open_clip's bundled BPE tokenizer, keeping ``*`` a token of its own.

The compact embedder and open_clip models share CLIP's byte-pair vocabulary (49 408 entries;
``open_clip.tokenizer.SimpleTokenizer`` reads it from the wheel, so nothing is downloaded). A
retrieval query marks each concept with ``*``; CLIP's pre-tokenizer would glue a ``*`` to
neighbouring punctuation (``*'s`` becomes one piece), so :meth:`PromptTokenizer.tokenize` pads
every ``*`` with spaces first: each ``*`` then maps to exactly one token, whose position a
method replaces with a learned embedding.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import torch
from open_clip.tokenizer import SimpleTokenizer

PLACEHOLDER = "*"
_PLACEHOLDER_PIECE = "*</w>"


def spaced_placeholders(text: str) -> str:
    """``text`` with every ``*`` surrounded by single spaces (whitespace collapsed)."""
    return re.sub(r"\s+", " ", text.replace(PLACEHOLDER, f" {PLACEHOLDER} ")).strip()


class PromptTokenizer:
    """CLIP BPE tokenization to a fixed context length, with ``*`` as one placeholder token.

    Args:
        context_length: tokens per prompt, start and end-of-text included; longer prompts are
            truncated (the end-of-text token is kept last, as open_clip does).
    """

    def __init__(self, context_length: int) -> None:
        if context_length < 3:
            raise ValueError(f"context_length must be at least 3, got {context_length}")
        self.context_length = context_length
        self._bpe = SimpleTokenizer(context_length=context_length)
        self.vocab_size: int = self._bpe.vocab_size
        self.start_id: int = self._bpe.sot_token_id
        self.end_id: int = self._bpe.eot_token_id
        self.placeholder_id: int = self._bpe.encoder[_PLACEHOLDER_PIECE]

    def tokenize(self, texts: Sequence[str]) -> torch.Tensor:
        """``(len(texts), context_length)`` int64 ids, zero-padded; one id per ``*``."""
        if isinstance(texts, str):
            raise TypeError("tokenize takes a sequence of strings, not one string")
        return self._bpe([spaced_placeholders(text) for text in texts]).to(torch.long)

    def placeholder_count(self, token_ids: torch.Tensor) -> torch.Tensor:
        """Number of ``*`` tokens kept in each row of ``token_ids`` (after truncation)."""
        return (token_ids == self.placeholder_id).sum(dim=1)
