"""``kdpe-gym retrieval-alpha-sweep`` (the concept/context bias probe) and ``kdpe-gym
retrieval-examples`` (pictures of a method's top-ranked images), both through ``gym.make``, and
``kdpe-gym train-mapping`` (the mapping network of PALAVRA, Pic2Word or SEARLE).

Errors the user can fix (:class:`~kdpe_gym.errors.InputError`) are printed by the CLI as one
line with exit status 2.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path


def _env_kwargs(root: str | None, split: str, shots: int) -> dict:
    kwargs = {"split": split, "shots": shots}
    if root:
        kwargs["root"] = root
    return kwargs


def _dataset_label(root: str | None) -> str:
    """``synthetic`` for a ``kdpe-gym retrieval-data`` folder (or the default), else its name."""
    if root is None or (Path(root) / "kdpe_gym_synthetic.json").exists():
        return "synthetic"
    return Path(root).name


def _alpha_sweep(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    from kdpe_gym.retrieval.methods.alpha_sweep import (
        DEFAULT_ALPHAS,
        alpha_sweep,
        sweep_markdown,
        write_sweep,
    )

    alphas = tuple(float(a) for a in args.alphas.split(",")) if args.alphas else DEFAULT_ALPHAS
    datasets = [(_dataset_label(args.root), args.root)]
    if args.real_root:
        datasets.append((f"real ({Path(args.real_root).name})", args.real_root))
    sweeps = {
        name: alpha_sweep(
            args.embedder,
            _env_kwargs(root, args.split, args.shots),
            alphas=alphas,
            seed=args.seed,
            device=args.device,
            progress=not args.quiet,
        )
        for name, root in datasets
    }
    written = write_sweep(sweeps, Path(args.out))
    print(sweep_markdown(sweeps))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _examples(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym

    import kdpe_gym  # noqa: F401 - registers the env ids
    from kdpe_gym.contracts.agent import AgentContext
    from kdpe_gym.contracts.family import method_spec
    from kdpe_gym.retrieval.methods.alpha_sweep import ENV_ID
    from kdpe_gym.retrieval.methods.examples import collect_examples, picture_path, plot_examples

    out = picture_path(args.out)
    env = gym.make(ENV_ID, **_env_kwargs(args.root, args.split, args.shots))
    try:
        spec = method_spec(args.method)
        agent = spec.build(
            AgentContext(
                method=args.method, artifact=args.embedder, options={"device": args.device}
            )
        )
        examples = collect_examples(env, agent, seed=args.seed, count=args.count, top=args.top)
        _, info = env.reset(seed=args.seed)
        path = plot_examples(
            examples, info["pool"], out, title=f"{spec.label}, k = {args.shots}, seed {args.seed}"
        )
    finally:
        env.close()
    summary = [{"query": e.text, "AP": round(e.ap, 4), "top": list(e.ranked)} for e in examples]
    print(json.dumps(summary, indent=1))
    print(f"wrote {path}")
    return 0


def _train_mapping(args: argparse.Namespace) -> int:
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import torch

    from kdpe_gym.errors import InputError
    from kdpe_gym.retrieval.methods.mapping import (
        MappingConfig,
        default_mapping_dir,
        pretraining_embeddings,
        train_mapping,
    )
    from kdpe_gym.retrieval.methods.resources import shared_embedder

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.out is None and args.embedder.startswith("open_clip:"):
        raise InputError("an open_clip embedder has no checkpoint folder: pass --out DIR")
    changes = {
        key: value
        for key, value in (
            ("steps", args.steps),
            ("batch_size", args.batch_size),
            ("seed", args.seed),
        )
        if value is not None
    }
    config = MappingConfig.for_style(args.style, **changes)
    out = Path(args.out) if args.out else default_mapping_dir(args.embedder, args.style)
    if (out / "mapping.json").exists() and not args.overwrite:
        raise InputError(f"{out} already holds a mapping; pass --overwrite to replace it")
    embedder = shared_embedder(args.embedder, args.device)
    embeddings, concepts, groups = pretraining_embeddings(
        embedder, Path(args.data), progress=not args.quiet
    )
    train_mapping(
        embedder,
        embeddings,
        concepts,
        groups,
        config,
        out,
        embedder_spec=args.embedder,
        overwrite=args.overwrite,
        progress=not args.quiet,
    )
    description = json.loads((out / "mapping.json").read_text())
    print(
        f"mapping complete: {out} ({args.style}, {config.steps} steps on "
        f"{description['images']} images of {description['concepts']} concepts, loss "
        f"{description['loss_first']:.3f} -> {description['loss_last']:.3f}, "
        f"{description['wall_s']:.0f} s)"
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``retrieval-alpha-sweep``, ``retrieval-examples`` and ``train-mapping``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--embedder",
        required=True,
        help="checkpoint folder (kdpe-gym train-embedder) or open_clip:MODEL:/path/to/weights",
    )
    common.add_argument(
        "--root", help="dataset root (default: the synthetic default dataset, generated if absent)"
    )
    common.add_argument("--split", default="test")
    common.add_argument("--shots", type=int, default=5, help="support images per concept")
    common.add_argument("--seed", type=int, default=0, help="episode seed (support draw)")
    common.add_argument("--device", default="cpu")
    common.add_argument("--quiet", action="store_true", help="no progress bars")

    sweep = subparsers.add_parser(
        "retrieval-alpha-sweep",
        parents=[common],
        help="mAP of norm((1-a)*concept images + a*context text) against a (bias probe)",
        description=(
            "The concept/context bias probe of the thesis (Fig. 7.5) through gym.make: one "
            "episode per alpha, same support draw; writes alpha_sweep.{json,md,png}."
        ),
    )
    sweep.add_argument("--alphas", help="comma-separated values in [0, 1] (default 0,0.1,...,1)")
    sweep.add_argument(
        "--real-root", help="also sweep a real ConCon-Chi copy (a second line in the plot)"
    )
    sweep.add_argument("--out", required=True, help="output folder")
    sweep.set_defaults(func=_alpha_sweep)

    examples = subparsers.add_parser(
        "retrieval-examples",
        parents=[common],
        help="a picture of a few queries, their ground truth and a method's top-ranked images",
    )
    examples.add_argument("--method", default="token", help="a retrieval method name")
    examples.add_argument("--count", type=int, default=4, help="queries shown")
    examples.add_argument("--top", type=int, default=5, help="top-ranked images shown")
    examples.add_argument("--out", required=True, help="PNG file to write")
    examples.set_defaults(func=_examples)

    mapping = subparsers.add_parser(
        "train-mapping",
        help="train the mapping network of PALAVRA, Pic2Word or SEARLE on pre-training images",
        description=(
            "Embed the single-concept pre-training images of DATA/training_pairs with the frozen "
            "embedder and train the style's image-to-token (or set-to-token) network; it is "
            "written to EMBEDDER/mappings/STYLE, where the methods look for it."
        ),
    )
    mapping.add_argument("--embedder", required=True, help="checkpoint folder or open_clip spec")
    mapping.add_argument("--data", required=True, help="synthetic dataset with training_pairs/")
    mapping.add_argument("--style", required=True, choices=["palavra", "pic2word", "searle"])
    mapping.add_argument("--out", help="mapping folder (default: EMBEDDER/mappings/STYLE)")
    mapping.add_argument("--steps", type=int, help="optimizer steps (default 1000)")
    mapping.add_argument("--batch-size", type=int, help="images or sets per step (default 128)")
    mapping.add_argument("--seed", type=int, help="seed of the weights and batches (default 0)")
    mapping.add_argument("--threads", type=int, help="torch threads")
    mapping.add_argument("--device", default="cpu")
    mapping.add_argument("--overwrite", action="store_true", help="replace an existing mapping")
    mapping.add_argument("--quiet", action="store_true", help="no progress bars")
    mapping.set_defaults(func=_train_mapping)
