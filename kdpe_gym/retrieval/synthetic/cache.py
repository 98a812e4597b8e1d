"""Where the default synthetic dataset lives, and making it there on first use.

``root=None`` in the retrieval env means :func:`default_dataset_root`:
``$KDPE_GYM_RETRIEVAL_ROOT`` when set, else ``$XDG_CACHE_HOME/kdpe_gym/retrieval/synthetic-v0``
(``~/.cache/kdpe_gym/retrieval/synthetic-v0`` without ``XDG_CACHE_HOME``). The folder holds
the default :class:`~kdpe_gym.retrieval.synthetic.generator.SyntheticConfig` dataset.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from kdpe_gym.retrieval.synthetic.generator import (
    MANIFEST,
    SyntheticConfig,
    generate_dataset,
    is_complete,
)

ROOT_ENV_VAR = "KDPE_GYM_RETRIEVAL_ROOT"
DEFAULT_FOLDER = "synthetic-v0"


def default_dataset_root() -> Path:
    """The folder of the default synthetic dataset (see the module docstring)."""
    override = os.environ.get(ROOT_ENV_VAR)
    if override:
        return Path(override).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache).expanduser() / "kdpe_gym" / "retrieval" / DEFAULT_FOLDER


def ensure_default_dataset(progress: bool = True) -> Path:
    """The default dataset's root, generated there first if it is absent or unfinished.

    Generating takes minutes (measured in the README); an unfinished generation resumes.
    Processes that start at once (a benchmark's workers) take turns on a lock file beside the
    folder: the first generates, the others then find the dataset complete.
    """
    root = default_dataset_root()
    if is_complete(root):
        return root
    root.parent.mkdir(parents=True, exist_ok=True)
    with open(root.parent / f".{root.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not is_complete(root):
                started = (root / MANIFEST).is_file()
                generate_dataset(root, SyntheticConfig(), resume=started, progress=progress)
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return root
