"""The ``kdpe-gym`` command line: one sub-command per job, each defined beside its code."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# Modules that contribute sub-commands. Each defines ``register(subparsers)``, which adds its
# parsers and sets ``func`` (called with the parsed namespace, returning an exit code).
COMMAND_MODULES: tuple[str, ...] = (
    "kdpe_gym.datasets.commands",
    "kdpe_gym.training.commands",
    "kdpe_gym.benchmark.commands",
    "kdpe_gym.main_job",
)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every registered sub-command."""
    parser = argparse.ArgumentParser(
        prog="kdpe-gym",
        description="Collect demonstrations, train Diffusion Policy, benchmark KDPE selection.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``kdpe-gym`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
