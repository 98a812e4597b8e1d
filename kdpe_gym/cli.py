"""The ``kdpe-gym`` command line: one sub-command per job, each defined beside its code."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from kdpe_gym.errors import InputError

# Modules that contribute sub-commands. Each defines ``register(subparsers)``, which adds its
# parsers and sets ``func`` (called with the parsed namespace, returning an exit code).
COMMAND_MODULES: tuple[str, ...] = (
    "kdpe_gym.datasets.commands",
    "kdpe_gym.training.commands",
    "kdpe_gym.benchmark.commands",
    "kdpe_gym.main_job",
    "kdpe_gym.retrieval.commands",
    "kdpe_gym.completion.commands",
    "kdpe_gym.viz.commands",
    "kdpe_gym.retrieval.embedders.commands",
    "kdpe_gym.retrieval.methods.commands",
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
    """Entry point of the ``kdpe-gym`` console script.

    Bad input (:class:`~kdpe_gym.errors.InputError`) is printed as one line on stderr with
    exit status 2; any other exception is a bug and propagates with its traceback.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as err:
        print(f"kdpe-gym {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
