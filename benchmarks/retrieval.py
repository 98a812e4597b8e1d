"""Embedding throughput and ranking time of the retrieval embedders on this machine.

Prints a Markdown table: images/s (224² uint8 inputs, preprocessing included), texts/s,
the time to rank the pool for one query (``pool @ q`` and a full descending sort), and the
time to learn the tokens of one episode (20 concepts, k = 5). Throughput does not depend on
the weights, so without ``--embedder`` a randomly initialised model of the ``cpu-small``
architecture is timed (say which in the README). With ``--dataset`` the pool size is that
dataset's and the pool's PNG decoding is timed too.

    python benchmarks/retrieval.py [--embedder SPEC] [--dataset ROOT] [--pool-size 3000]
                                   [--repeats 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``run()`` after one warm-up call."""
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def untrained_cpu_small():
    """A ``cpu-small``-architecture compact embedder with seeded random weights."""
    from kdpe_gym.retrieval.embedders.compact import CompactEmbedder
    from kdpe_gym.retrieval.embedders.model import CompactDualEncoder
    from kdpe_gym.retrieval.embedders.presets import get_preset

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        model = CompactDualEncoder(get_preset("cpu-small").model)
    return CompactEmbedder(model)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--embedder", help="checkpoint folder or open_clip:MODEL:PATH")
    parser.add_argument("--dataset", help="a ConCon-Chi-layout dataset root (pool size, PNGs)")
    parser.add_argument("--pool-size", type=int, default=3000)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    from kdpe_gym.retrieval.embedders.loading import load_embedder
    from kdpe_gym.retrieval.methods.concept_tokens import TokenConfig, learn_concept_tokens

    embedder = load_embedder(args.embedder) if args.embedder else untrained_cpu_small()
    label = args.embedder or "cpu-small architecture, random weights"
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (224, 224, 3), dtype=np.uint8) for _ in range(args.batch)]
    texts = [f"a red toy robot with a blue antenna number {i} wearing a hat" for i in range(64)]

    image_s = median_seconds(lambda: embedder.encode_images(images), args.repeats)
    text_s = median_seconds(lambda: embedder.encode_texts(texts), args.repeats)

    pool_size = args.pool_size
    decode_ms = None
    if args.dataset:
        from kdpe_gym.retrieval.datasets import ImagePool, load_conconchi

        pool = ImagePool(load_conconchi(args.dataset))
        pool_size = len(pool)
        sample = range(min(64, pool_size))
        decode_ms = 1e3 * median_seconds(lambda: [pool[i] for i in sample], 1) / len(sample)
    pool_embeddings = torch.nn.functional.normalize(
        torch.randn(pool_size, embedder.embed_dim, generator=torch.Generator().manual_seed(0)),
        dim=-1,
    )
    query = pool_embeddings[0]

    def rank() -> np.ndarray:
        scores = (pool_embeddings @ query).numpy()
        return np.argsort(-scores, kind="stable")

    rank_ms = 1e3 * median_seconds(rank, max(20, args.repeats))

    support = torch.nn.functional.normalize(
        torch.randn(20, 5, embedder.embed_dim, generator=torch.Generator().manual_seed(1)), dim=-1
    )
    token_s = median_seconds(
        lambda: learn_concept_tokens(embedder, support, None, TokenConfig()), 1
    )

    print(f"embedder: {label}; torch threads: {args.threads}; batch {args.batch}")
    print()
    print("| measure | value |")
    print("|---|---:|")
    print(f"| images/s (224² input, resize included) | {len(images) / image_s:.0f} |")
    print(f"| texts/s | {len(texts) / text_s:.0f} |")
    print(f"| rank one query over a pool of {pool_size} (ms) | {rank_ms:.2f} |")
    pool_s = pool_size * image_s / len(images)
    print(f"| embed the pool of {pool_size} (s, from arrays) | {pool_s:.1f} |")
    if decode_ms is not None:
        print(f"| decode one pool PNG (ms) | {decode_ms:.2f} |")
    print(f"| learn 20 concept tokens, k = 5, {TokenConfig().steps} steps (s) | {token_s:.2f} |")


if __name__ == "__main__":
    main()
