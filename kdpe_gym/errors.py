"""The error type for bad input from a user: the command line prints it as one line.

Anything a user can get wrong (a path that does not exist, an unknown task or method, a corrupt
file, a checkpoint that does not fit its env) raises :class:`InputError` with a message that
names the problem and what to do. ``kdpe-gym`` prints such errors as one line and exits with
status 2; every other exception is a bug and keeps its traceback. ``InputError`` is a
``ValueError``, so code that catches ``ValueError`` keeps working.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input from the user (a flag, a path, a file's content); the message says what to do."""


class MissingInputError(InputError, FileNotFoundError):
    """A file or folder the user named does not exist."""
