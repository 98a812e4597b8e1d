"""``kdpe-gym train``: train Diffusion Policy on a kdpe-gym dataset through LeRobot."""

from __future__ import annotations

import argparse
from pathlib import Path

from kdpe_gym.manipulation.policies.checkpoints import RUN_LAST_POLICY
from kdpe_gym.manipulation.training.chunks import MAX_IMAGE_BYTES
from kdpe_gym.manipulation.training.presets import PRESETS, get_preset
from kdpe_gym.manipulation.training.trainer import BACKBONES, DATA_PATHS, OBSERVATIONS, train

ENGINES = ("kdpe", "lerobot")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``train`` sub-command."""
    parser = subparsers.add_parser(
        "train",
        help="train Diffusion Policy (LeRobot) on a dataset and write a LeRobot checkpoint",
        description=(
            "Train LeRobot's Diffusion Policy with absolute 10-D actions (horizon 16, 2 "
            "observation steps, 8 executed actions). Engine 'kdpe' (default): kdpe-gym's loop "
            "over LeRobot's components, fast on a CPU; the output folder is a LeRobot checkpoint "
            "(config.json, model.safetensors, pre/post processors). Engine 'lerobot': LeRobot's "
            "own loop (lerobot-train, with accelerate); the output folder is LeRobot's run "
            "directory. Rerun with --resume to continue from the last save."
        ),
    )
    parser.add_argument("--dataset", required=True, help="dataset folder (kdpe-gym collect)")
    parser.add_argument("--out", required=True, help="checkpoint folder to write")
    parser.add_argument(
        "--filter",
        action="append",
        dest="filters",
        help="keep only episodes matching this name (ph, mh, better, okay, worse, an operator);"
        " repeat to require several",
    )
    parser.add_argument(
        "--backbone",
        choices=BACKBONES,
        default="cnn",
        help="denoiser network: cnn = LeRobot's UNet DiffusionPolicy (type 'diffusion_min_range'); "
        "transformer = kdpe-gym's transformer denoiser (type 'diffusion_transformer')",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="kdpe",
        help="kdpe = kdpe-gym's loop (in-memory low-dim windows, fastest on CPU); lerobot = "
        "LeRobot's training loop via lerobot-train (accelerate, multi-GPU, LeRobot run layout)",
    )
    parser.add_argument(
        "--num-workers",
        type=int,
        default=0,
        help="DataLoader worker processes (camera datasets too large to decode into memory, "
        "and every dataset with --engine lerobot)",
    )
    parser.add_argument(
        "--data-path",
        choices=DATA_PATHS,
        default="auto",
        help="where training windows come from (--engine kdpe): memory = the table and every "
        "camera frame decoded once and held in memory; loader = LeRobot's DataLoader, decoding "
        "each sample; auto = memory unless the decoded frames exceed "
        f"{MAX_IMAGE_BYTES / 1024**3:g} GiB",
    )
    parser.add_argument(
        "--observations",
        choices=OBSERVATIONS,
        default="auto",
        help="policy inputs: low_dim = robot + object state; image = robot state + cameras "
        "(no object state, as robomimic's image policies); all; auto = image if the dataset "
        "has cameras, else low_dim",
    )
    parser.add_argument("--preset", choices=sorted(PRESETS), default="cpu-small")
    parser.add_argument("--steps", type=int, help="override the preset's number of steps")
    parser.add_argument("--batch-size", type=int, help="override the preset's batch size")
    parser.add_argument("--seed", type=int, help="override the preset's training seed")
    parser.add_argument("--device", default="cpu", help="torch device (cpu, cuda, cuda:1, ...)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.set_defaults(func=run)


def check_input(args: argparse.Namespace) -> None:
    """Refuse bad ``train`` arguments before any model is built, with one clear message.

    Checks the dataset (exists, is a complete kdpe-gym dataset, has every ``--filter``), the
    counts, the device and whether ``--out`` fits ``--resume`` for the chosen engine.

    Raises:
        MissingInputError: the dataset folder, or the run to resume, does not exist.
        InputError: anything else the user has to change.
    """
    import torch

    from kdpe_gym.errors import InputError, MissingInputError
    from kdpe_gym.manipulation.datasets.lerobot_io import available_filters, read_marker
    from kdpe_gym.manipulation.training.lerobot_engine import TRAIN_CONFIG_FILE
    from kdpe_gym.manipulation.training.trainer import STATE_FILE

    root = Path(args.dataset)
    if not root.exists():
        raise MissingInputError(
            f"--dataset {root} does not exist; pass a folder written by `kdpe-gym collect` or "
            "`kdpe-gym convert robomimic`"
        )
    marker = read_marker(root)  # DatasetError (an InputError) unless it is a complete dataset
    batch_size = args.batch_size or get_preset(args.preset).batch_size
    if not args.filters and int(marker.get("frames", batch_size)) < batch_size:
        raise InputError(
            f"--dataset {root} has {marker['frames']} frames, fewer than one batch of "
            f"{batch_size}; collect more demonstrations or pass a smaller --batch-size"
        )
    unknown = [f for f in args.filters or () if f not in available_filters(root)]
    if unknown:
        raise InputError(
            f"--filter {unknown} matches no episode of {root}; it has {available_filters(root)}"
        )
    for flag, value, least in (
        ("--steps", args.steps, 1),
        ("--batch-size", args.batch_size, 1),
        ("--num-workers", args.num_workers, 0),
    ):
        if value is not None and value < least:
            raise InputError(f"{flag} must be >= {least}, got {value}")
    try:
        device = torch.device(args.device)
    except RuntimeError:
        raise InputError(
            f"--device {args.device!r} is not a torch device (cpu, cuda, cuda:1, ...)"
        ) from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"--device {args.device} needs CUDA, which this machine lacks; use cpu")
    out = Path(args.out)
    if args.engine == "lerobot":
        has_run = (out / RUN_LAST_POLICY / TRAIN_CONFIG_FILE).is_file()
        if args.resume and not has_run:
            raise MissingInputError(f"nothing to resume in --out {out}; drop --resume")
        if out.exists() and not args.resume:
            raise InputError(f"--out {out} already exists; pass --resume or choose a new --out")
    else:
        has_run = (out / STATE_FILE).is_file()
        if args.resume and not has_run:
            raise MissingInputError(
                f"nothing to resume in --out {out} (no {STATE_FILE}); drop --resume"
            )
        if has_run and not args.resume:
            raise InputError(
                f"--out {out} already holds a training run; pass --resume or choose a new --out"
            )
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out} is a file; pass a folder for the checkpoint")


def run(args: argparse.Namespace) -> int:
    """Run ``kdpe-gym train`` with parsed arguments; returns the exit code."""
    check_input(args)
    preset = get_preset(args.preset).with_overrides(
        steps=args.steps, batch_size=args.batch_size, seed=args.seed
    )
    options = {
        "backbone": args.backbone,
        "filters": args.filters,
        "resume": args.resume,
        "device": args.device,
        "num_workers": args.num_workers,
        "observations": args.observations,
    }
    if args.engine == "lerobot":
        from kdpe_gym.manipulation.training.lerobot_engine import train_with_lerobot

        out = train_with_lerobot(args.dataset, args.out, preset, **options)
    else:
        out = train(
            args.dataset,
            args.out,
            preset,
            data_path=args.data_path,
            progress=not args.no_progress,
            **options,
        )
    print(f"checkpoint written to {out}")
    return 0
