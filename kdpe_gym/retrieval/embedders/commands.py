"""``kdpe-gym train-embedder``: train the compact embedder on a synthetic dataset's training pairs.

Errors the user can fix (:class:`~kdpe_gym.errors.InputError`: a missing dataset, an existing
checkpoint without ``--resume``/``--overwrite``, an unknown preset) are printed by the CLI as one
line with exit status 2; an interruption keeps the last checkpoint (every ``save_every`` steps)
and says how to resume.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from kdpe_gym.retrieval.embedders.presets import PRESETS, get_preset


def _train_embedder(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import torch

    from kdpe_gym.errors import InputError
    from kdpe_gym.retrieval.embedders.checkpoints import DESCRIPTION_FILE
    from kdpe_gym.retrieval.embedders.pairs import load_caption_pairs
    from kdpe_gym.retrieval.embedders.training import train_embedder

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    preset = get_preset(args.preset).with_overrides(
        steps=args.steps, batch_size=args.batch_size, seed=args.seed, lr=args.lr
    )
    out = Path(args.out)
    if (out / DESCRIPTION_FILE).exists() and not (args.resume or args.overwrite):
        raise InputError(
            f"{out} already holds an embedder checkpoint; pass --resume to continue it or "
            "--overwrite to start over"
        )
    if args.validate_every and not args.validate_on:
        raise InputError("--validate-every needs --validate-on VAL (a dataset of another seed)")
    pairs = load_caption_pairs(Path(args.data), preset.model.image_size, progress=not args.quiet)
    validate = None
    if args.validate_on:
        from kdpe_gym.retrieval.embedders.validation import load_validation_set, validation_scores

        held = load_validation_set(
            args.validate_on, preset.model.image_size, progress=not args.quiet
        )

        def validate(model):
            return validation_scores(model, held)

    every = args.validate_every if args.validate_every is not None else preset.save_every
    try:
        train_embedder(
            pairs,
            preset,
            out,
            resume=args.resume,
            overwrite=args.overwrite,
            progress=not args.quiet,
            validate=validate,
            validate_every=every if validate is not None else 0,
        )
    except KeyboardInterrupt:
        print(
            f"interrupted: the last checkpoint in {out} is kept; rerun the same command with "
            "--resume to continue",
            file=sys.stderr,
        )
        return 130
    training = json.loads((out / DESCRIPTION_FILE).read_text())["training"]
    print(
        f"embedder complete: {out} ({training['steps_done']} steps on {training['pairs']} pairs, "
        f"final loss {training['loss']:.4f}, {training['wall_s']:.0f} s of training)"
    )
    if training.get("best_step") is not None:
        print(f"best validation score at step {training['best_step']}: {out / 'best'}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``train-embedder`` to the ``kdpe-gym`` command line."""
    parser = subparsers.add_parser(
        "train-embedder",
        help="train the compact CLIP-style embedder on a synthetic dataset's training pairs",
        description=(
            "Contrastively train the compact dual encoder (CNN image tower, BPE text "
            "transformer) on DATA/training_pairs (pre-training concepts unlike the test ones, "
            "in the known contexts) and write a checkpoint folder usable as --embedder / "
            "method artifact."
        ),
    )
    parser.add_argument(
        "--data", required=True, help="synthetic dataset folder (kdpe-gym retrieval-data --out)"
    )
    parser.add_argument("--out", required=True, help="checkpoint folder to write")
    parser.add_argument(
        "--preset", default="cpu-small", choices=sorted(PRESETS), help="default: cpu-small"
    )
    parser.add_argument("--steps", type=int, help="optimizer steps (default: the preset's)")
    parser.add_argument("--batch-size", type=int, help="pairs per step (default: the preset's)")
    parser.add_argument("--lr", type=float, help="peak learning rate (default: the preset's)")
    parser.add_argument("--seed", type=int, help="training seed (default: the preset's, 0)")
    parser.add_argument("--threads", type=int, help="torch threads (default: torch's choice)")
    parser.add_argument(
        "--validate-on",
        help="dataset folder of another seed (kdpe-gym retrieval-data --seed 1 --training-pairs "
        "0) whose test split scores the model during training; the best model goes to OUT/best",
    )
    parser.add_argument(
        "--validate-every", type=int, help="steps between validations (default: save_every)"
    )
    parser.add_argument("--resume", action="store_true", help="continue an unfinished run")
    parser.add_argument("--overwrite", action="store_true", help="start over in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(func=_train_embedder)
