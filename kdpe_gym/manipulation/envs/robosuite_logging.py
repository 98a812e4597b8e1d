"""Keep robosuite's routine notices out of kdpe-gym's output, and nothing else.

robosuite 1.5.1 logs through its own logger (``robosuite_logs``, console level INFO): at
import, three lines asking for a private macro file and two about optional packages
(``robosuite_models``, the mink IK of the GR1 robot) that no kdpe-gym task uses; at every env
built, an INFO line naming the controller file it loaded. :class:`RobosuiteNoticeFilter` drops
exactly those (records below WARNING and the five import notices); every other robosuite
warning or error still reaches the console. kdpe-gym's own warnings and errors do not go
through this logger and are never filtered.

The filter is attached to the logger object, which :mod:`logging` creates on first use, so it
works whether or not robosuite is already imported, and survives robosuite re-configuring its
handlers and level at import. Importing :mod:`kdpe_gym.manipulation.envs` installs it.
"""

from __future__ import annotations

import logging

ROBOSUITE_LOGGER = "robosuite_logs"
"""The name robosuite 1.5's ``ROBOSUITE_DEFAULT_LOGGER`` is registered under."""

IMPORT_NOTICES: tuple[str, ...] = (
    "No private macro file found!",
    "It is recommended to use a private macro file",
    "To setup, run: python ",
    "Could not import robosuite_models.",
    "Could not load the mink-based whole-body IK.",
)
"""Starts of the warnings robosuite logs at every import about its own optional set-up."""


class RobosuiteNoticeFilter(logging.Filter):
    """Drops robosuite's INFO/DEBUG records and its five import-time set-up notices."""

    def filter(self, record: logging.LogRecord) -> bool:
        """False (drop) for a routine notice, True for anything worth showing."""
        if record.levelno < logging.WARNING:
            return False
        message = record.getMessage()
        return not message.startswith(IMPORT_NOTICES)


def quiet_robosuite_logger() -> None:
    """Attach :class:`RobosuiteNoticeFilter` to robosuite's logger (once; idempotent)."""
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    if not any(isinstance(f, RobosuiteNoticeFilter) for f in logger.filters):
        logger.addFilter(RobosuiteNoticeFilter())
