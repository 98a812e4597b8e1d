"""``kdpe-gym retrieval-data``: render the synthetic concept–context dataset (ConCon-Chi layout).

Prints Table 7.1's statistics of the result. Errors the user can fix (an existing folder, a
config that differs from the one being resumed, bad numbers) are one line with exit code 2,
an interruption exit code 130 (rerun with ``--resume``).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from kdpe_gym.commands import interruptible
from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.synthetic.generator import SyntheticConfig

INTERRUPTED = "interrupted: every finished image is kept; rerun the same command with --resume"
"""What a Ctrl-C prints (exit 130): the finished images are on disk."""


def _retrieval_data(args: argparse.Namespace) -> int:
    from kdpe_gym.retrieval.datasets import dataset_statistics, load_conconchi
    from kdpe_gym.retrieval.synthetic import default_dataset_root, generate_dataset

    out = args.out or str(default_dataset_root())
    try:
        config = SyntheticConfig(
            seed=args.seed,
            concepts=args.concepts,
            chimeras=args.chimeras,
            images_per_query=args.images_per_query,
            support_images=args.support_images,
            image_size=args.image_size,
            coverage=args.coverage,
            pairs_per_context=args.pairs_per_context,
            triples_per_context=args.triples_per_context,
            negative_images=args.negatives,
            contexts_per_kind=args.contexts_per_kind,
            training_concepts=args.training_concepts,
            training_chimeras=args.training_chimeras,
            training_pairs=args.training_pairs,
            training_views=args.training_views,
            training_image_size=args.training_image_size,
            scene_captions=args.scene_captions,
        )
        started = time.perf_counter()
        root = generate_dataset(
            out, config, resume=args.resume, overwrite=args.overwrite, progress=not args.quiet
        )
    except InputError as exc:
        print(f"kdpe-gym retrieval-data: error: {exc}", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - started
    statistics = dataset_statistics(load_conconchi(root))
    print(f"dataset complete: {root} ({elapsed / 60:.1f} min)")
    print(statistics.markdown())
    return 0


def register(subparsers: Any) -> None:
    """Add ``retrieval-data`` to the CLI."""
    defaults = SyntheticConfig()
    p = subparsers.add_parser(
        "retrieval-data",
        help="render the synthetic personalized-retrieval dataset (ConCon-Chi layout)",
        description="Render, with MuJoCo offscreen, a concept-context dataset in ConCon-Chi's "
        "layout (data/annotations/{train,test}.json, data/images) plus a pre-training set of "
        "image-caption pairs of other concepts in the known contexts (training_pairs/). Same "
        "seed, same bytes; "
        "an interrupted run continues with --resume.",
    )
    p.add_argument(
        "--out",
        help="dataset root to create (default: $KDPE_GYM_RETRIEVAL_ROOT or "
        "~/.cache/kdpe_gym/retrieval/synthetic-v0, the folder root=None reads)",
    )
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--concepts", type=int, default=defaults.concepts)
    p.add_argument("--chimeras", type=int, default=defaults.chimeras)
    p.add_argument("--images-per-query", type=int, default=defaults.images_per_query)
    p.add_argument("--support-images", type=int, default=defaults.support_images)
    p.add_argument("--image-size", type=int, default=defaults.image_size)
    p.add_argument(
        "--coverage",
        type=float,
        default=defaults.coverage,
        help="share of the concepts each single-concept context applies to",
    )
    p.add_argument("--pairs-per-context", type=int, default=defaults.pairs_per_context)
    p.add_argument("--triples-per-context", type=int, default=defaults.triples_per_context)
    p.add_argument("--negatives", type=int, default=defaults.negative_images)
    p.add_argument(
        "--contexts-per-kind",
        type=int,
        help="keep only the first N contexts of each kind (small datasets); default all 62",
    )
    p.add_argument("--training-concepts", type=int, default=defaults.training_concepts)
    p.add_argument("--training-chimeras", type=int, default=defaults.training_chimeras)
    p.add_argument(
        "--training-pairs",
        type=int,
        default=defaults.training_pairs,
        help="image-caption pairs of the training set (0: none)",
    )
    p.add_argument(
        "--training-views",
        type=int,
        default=defaults.training_views,
        help="images per training scene (positives of each other)",
    )
    p.add_argument("--training-image-size", type=int, default=defaults.training_image_size)
    p.add_argument(
        "--scene-captions",
        type=float,
        default=defaults.scene_captions,
        help="share of training images captioned by their context alone (default 0)",
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument("--resume", action="store_true", help="continue an interrupted run")
    group.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=interruptible(_retrieval_data, INTERRUPTED))
