"""Where a checkpoint lives: a policy folder, or a LeRobot training run directory.

``kdpe-gym train`` (default engine) writes the policy folder itself; ``kdpe-gym train --engine
lerobot`` and ``lerobot-train`` write a run directory whose latest policy is
``checkpoints/last/pretrained_model``. Loaders accept either.
"""

from __future__ import annotations

from pathlib import Path

from kdpe_gym.errors import MissingInputError

CONFIG_FILE = "config.json"
RUN_LAST_POLICY = Path("checkpoints") / "last" / "pretrained_model"


def resolve_checkpoint(path: str | Path) -> Path:
    """The policy folder (holding ``config.json``) that ``path`` names.

    ``path`` may be the folder itself or a LeRobot run directory (its last checkpoint is
    used). Raises :class:`~kdpe_gym.errors.MissingInputError` (a ``FileNotFoundError``) saying
    what was looked for otherwise.
    """
    path = Path(path)
    if (path / CONFIG_FILE).is_file():
        return path
    last = path / RUN_LAST_POLICY
    if (last / CONFIG_FILE).is_file():
        return last
    raise MissingInputError(
        f"no checkpoint at {path}: expected {path / CONFIG_FILE} (a policy folder written by "
        f"`kdpe-gym train --out`) or {last / CONFIG_FILE} (a LeRobot run directory written by "
        "`kdpe-gym train --engine lerobot` or `lerobot-train`)"
    )
