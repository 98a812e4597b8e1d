"""The ``kdpe-gym`` command line: one sub-command per job, each defined beside its code."""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
from collections.abc import Sequence

from kdpe_gym.errors import InputError

COMMANDS: dict[str, str] = {
    "collect": "kdpe_gym.manipulation.datasets.commands",
    "convert": "kdpe_gym.manipulation.datasets.commands",
    "export": "kdpe_gym.manipulation.datasets.commands",
    "train": "kdpe_gym.manipulation.training.commands",
    "bench": "kdpe_gym.benchmark.commands",
    "report": "kdpe_gym.benchmark.commands",
    "replay": "kdpe_gym.benchmark.commands",
    "main-job": "kdpe_gym.main_job",
    "view": "kdpe_gym.viz.commands",
    "retrieval-data": "kdpe_gym.retrieval.commands",
    "train-embedder": "kdpe_gym.retrieval.embedders.commands",
    "retrieval-alpha-sweep": "kdpe_gym.retrieval.methods.commands",
    "retrieval-examples": "kdpe_gym.retrieval.methods.commands",
    "train-mapping": "kdpe_gym.retrieval.methods.commands",
    "completion-data": "kdpe_gym.grasping.completion.commands",
    "train-completion": "kdpe_gym.grasping.completion.commands",
    "eval-completion": "kdpe_gym.grasping.completion.commands",
    "completion-figures": "kdpe_gym.grasping.completion.commands",
    "completion-report": "kdpe_gym.grasping.completion.commands",
}
"""Sub-command -> the module that defines it (``register(subparsers)`` adds its parsers and
sets ``func``, called with the parsed namespace and returning an exit code). Only the module of
the command being run is imported, so ``kdpe-gym bench`` does not load the retrieval models."""

COMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(COMMANDS.values()))
"""Every module contributing sub-commands, in help order."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: with every sub-command, or only with the module of ``command``."""
    parser = argparse.ArgumentParser(
        prog="kdpe-gym",
        description="Collect demonstrations, train Diffusion Policy, benchmark KDPE selection, "
        "grasping from a partial view and personalized retrieval.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = [COMMANDS[command]] if command in COMMANDS else COMMAND_MODULES
    for name in modules:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``kdpe-gym`` console script.

    Bad input (:class:`~kdpe_gym.errors.InputError`) is printed as one line on stderr with
    exit status 2; any other exception is a bug and propagates with its traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    exit_on_sigterm()
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command)
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except InputError as err:
        print(f"kdpe-gym {args.command}: error: {err}", file=sys.stderr)
        return 2


def exit_on_sigterm() -> None:
    """Turn SIGTERM (``kill``, a job scheduler's stop) into :class:`SystemExit` in this process.

    Python's default SIGTERM ends the interpreter without unwinding, so the worker processes a
    command spawned (the main job's parallel stages, ``bench --processes``) were left running,
    orphaned; unwinding runs the ``finally`` blocks that terminate them. Only the main thread
    may install a handler; elsewhere this does nothing.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_exit)


def _raise_exit(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


if __name__ == "__main__":
    sys.exit(main())
