"""``kdpe-gym`` sub-commands of the datasets package: collect, convert robomimic, export robomimic.

Each handler returns an exit code. Errors the user can fix (bad input, existing folders,
unknown names, corrupt files) are :class:`~kdpe_gym.errors.InputError`, printed by the CLI as
one line on stderr with exit code 2; an interruption exits with 130.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from kdpe_gym.commands import interruptible
from kdpe_gym.manipulation.datasets.collect import CollectionConfig, collect

INTERRUPTED = (
    "interrupted: every finished episode is kept; rerun the same command with --resume to continue"
)
"""What a Ctrl-C prints (exit 130): the finished episodes are on disk."""


def _collect(args: argparse.Namespace) -> int:
    config = CollectionConfig(
        task=args.task,
        profile=args.profile,
        episodes=args.episodes,
        seed=args.seed,
        images=args.images,
        cameras=tuple(args.cameras or ()),
        image_size=args.image_size,
        horizon=args.horizon,
        max_attempts=args.max_attempts,
        pauses=not args.no_pauses,
    )
    out = collect(
        config, args.out, resume=args.resume, overwrite=args.overwrite, progress=not args.quiet
    )
    print(f"dataset complete: {out}")
    return 0


def _convert_robomimic(args: argparse.Namespace) -> int:
    from kdpe_gym.manipulation.datasets.robomimic_hdf5 import convert_robomimic

    out = convert_robomimic(
        Path(args.file),
        Path(args.out),
        overwrite=args.overwrite,
        profile=args.profile,
        progress=not args.quiet,
    )
    print(f"dataset complete: {out}")
    return 0


def _export_robomimic(args: argparse.Namespace) -> int:
    from kdpe_gym.manipulation.datasets.robomimic_hdf5 import export_robomimic

    out = export_robomimic(Path(args.dir), Path(args.out), overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


def register(subparsers: Any) -> None:
    """Add ``collect``, ``convert robomimic`` and ``export robomimic`` to the CLI."""
    p = subparsers.add_parser(
        "collect",
        help="collect scripted demonstrations into a LeRobot dataset",
        description="Collect successful scripted demonstrations (ph: one proficient operator; "
        "mh: six operators, 2 better / 2 okay / 2 worse) into a LeRobot dataset. Interrupted "
        "collections keep every finished episode; rerun with --resume.",
    )
    p.add_argument("--task", required=True, help="task name, e.g. Lift, Can, Square")
    p.add_argument("--profile", default="ph", choices=["ph", "mh"])
    p.add_argument("--episodes", type=int, default=200, help="successful demos to keep")
    p.add_argument("--out", required=True, help="output folder (the dataset root)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first attempt")
    p.add_argument("--images", action="store_true", help="also record camera videos")
    p.add_argument("--cameras", nargs="+", help="cameras (default: the task's two)")
    p.add_argument("--image-size", type=int, default=84)
    p.add_argument("--horizon", type=int, help="step limit (default: robomimic's, +100 for mh)")
    p.add_argument(
        "--max-attempts",
        type=int,
        help="give up after this many attempts (default: 3 x episodes + 20; raise it for an "
        "expert with a low success rate, e.g. ToolHang mh)",
    )
    p.add_argument(
        "--no-pauses",
        action="store_true",
        help="operators keep their speed, jitter, detours and missed grasps but never pause; "
        "episodes get the filter key 'nopause'",
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument("--resume", action="store_true", help="continue an interrupted run")
    group.add_argument("--overwrite", action="store_true", help="delete --out first")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=interruptible(_collect, INTERRUPTED))

    for verb, helptext in (
        ("convert", "convert a robomimic HDF5 file into a LeRobot dataset"),
        ("export", "export a LeRobot dataset to robomimic's HDF5 layout"),
    ):
        parser = subparsers.add_parser(verb, help=helptext, description=helptext)
        formats = parser.add_subparsers(dest="format", metavar="FORMAT", required=True)
        fmt = formats.add_parser("robomimic", help=helptext, description=helptext)
        if verb == "convert":
            fmt.add_argument("file", help="robomimic HDF5 file")
            fmt.add_argument("--out", required=True, help="output dataset folder")
            fmt.add_argument(
                "--profile",
                help="profile name stored with each episode (default: mh when the "
                "file has better/okay/worse masks, else ph)",
            )
            fmt.add_argument("--quiet", action="store_true", help="no progress bar")
            fmt.set_defaults(func=interruptible(_convert_robomimic, INTERRUPTED))
        else:
            fmt.add_argument("dir", help="dataset folder written by kdpe-gym")
            fmt.add_argument("--out", required=True, help="output .hdf5 file")
            fmt.set_defaults(func=interruptible(_export_robomimic, INTERRUPTED))
        fmt.add_argument("--overwrite", action="store_true", help="replace an existing output")
