"""Process-wide caches of what every method of a benchmark run shares: loaded embedders and the
pool's embeddings.

A benchmark builds one agent per (method, shots, repeat) column, all over the same embedder and
pool. The embedder is loaded once per ``(spec, device)`` and the pool embedded once per
``(spec, device, pool.identity)``; embeddings are a deterministic function of those keys, so
sharing them changes no result. The caches hold a few entries (oldest dropped first).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from kdpe_gym.retrieval.embedders.loading import load_embedder
from kdpe_gym.retrieval.embedders.protocol import Embedder

_MAX_ENTRIES = 4
_EMBEDDERS: OrderedDict[tuple[str, str], Embedder] = OrderedDict()
_POOL_EMBEDDINGS: OrderedDict[tuple[str, str, str], torch.Tensor] = OrderedDict()


def _remember(cache: OrderedDict, key: Any, value: Any) -> None:
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > _MAX_ENTRIES:
        cache.popitem(last=False)


def shared_embedder(spec: str, device: str = "cpu") -> Embedder:
    """The embedder of ``spec`` on ``device``, loaded on first use."""
    key = (str(spec), str(device))
    if key not in _EMBEDDERS:
        _remember(_EMBEDDERS, key, load_embedder(spec, device=device))
    return _EMBEDDERS[key]


def embed_images_in_chunks(
    embedder: Embedder,
    images: Sequence[np.ndarray],
    chunk: int = 256,
    progress: bool = False,
    description: str = "embed pool",
) -> torch.Tensor:
    """``(len(images), d)`` embeddings, reading ``images[i]`` one at a time (a lazy pool)."""
    parts = [torch.zeros((0, embedder.embed_dim))]
    starts = range(0, len(images), chunk)
    for start in tqdm(starts, desc=description, disable=not progress):
        batch = [images[i] for i in range(start, min(start + chunk, len(images)))]
        parts.append(embedder.encode_images(batch))
    return torch.cat(parts)


def pool_embeddings(
    spec: str, device: str, embedder: Embedder, pool: Sequence[np.ndarray], progress: bool = False
) -> torch.Tensor:
    """The pool's ``(pool_size, d)`` embeddings, computed once per (embedder, pool).

    ``pool`` is keyed by its ``identity`` attribute (the env's ``ImagePool``); a pool without
    one (a plain list) is embedded every time.
    """
    identity = getattr(pool, "identity", None)
    if identity is None:
        return embed_images_in_chunks(embedder, pool, progress=progress)
    key = (str(spec), str(device), str(identity))
    cached = _POOL_EMBEDDINGS.get(key)
    if cached is None or cached.shape[0] != len(pool):
        cached = embed_images_in_chunks(embedder, pool, progress=progress)
        _remember(_POOL_EMBEDDINGS, key, cached)
    return cached
