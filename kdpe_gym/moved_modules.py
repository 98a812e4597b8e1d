"""Import paths of the previous release, kept working for one release with a warning.

Each family now lives in one package (``kdpe_gym.manipulation``, ``kdpe_gym.grasping``,
``kdpe_gym.retrieval``) and what two families share sits at the top of the package. Importing
an old path (``kdpe_gym.wrappers``, ``kdpe_gym.envs.grasping.env``, ``kdpe_gym.completion``, …)
gives the module at its new path — the same module object, so classes and registries are
shared — and a :class:`DeprecationWarning` naming the new path.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import warnings
from types import ModuleType

MOVED: dict[str, str] = {
    "kdpe_gym.envs.grasping": "kdpe_gym.grasping",
    "kdpe_gym.envs.retrieval": "kdpe_gym.retrieval",
    "kdpe_gym.envs.global_rng": "kdpe_gym.seeding",
    "kdpe_gym.envs.rendering": "kdpe_gym.rendering",
    "kdpe_gym.envs": "kdpe_gym.manipulation.envs",
    "kdpe_gym.completion": "kdpe_gym.grasping.completion",
    "kdpe_gym.benchmark.statistics": "kdpe_gym.statistics",
    "kdpe_gym.benchmark.manipulation_report": "kdpe_gym.manipulation.report",
    "kdpe_gym.benchmark.grasping_report": "kdpe_gym.grasping.report",
    "kdpe_gym.wrappers": "kdpe_gym.manipulation.wrappers",
    "kdpe_gym.datasets": "kdpe_gym.manipulation.datasets",
    "kdpe_gym.policies": "kdpe_gym.manipulation.policies",
    "kdpe_gym.training": "kdpe_gym.manipulation.training",
}
"""Old module path (and everything under it) -> its new path."""


def new_path(name: str) -> str | None:
    """The current path of a module imported by its old ``name`` (``None``: not moved)."""
    for old in sorted(MOVED, key=len, reverse=True):
        if name == old or name.startswith(old + "."):
            return MOVED[old] + name[len(old) :]
    return None


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(self.target)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module at the new path is already imported."""


class MovedModuleFinder(importlib.abc.MetaPathFinder):
    """Resolves the old paths of :data:`MOVED` to the modules at their new paths."""

    def find_spec(self, fullname: str, path=None, target=None):
        """A spec for an old path (with a warning), else ``None``."""
        target_name = new_path(fullname)
        if target_name is None:
            return None
        warnings.warn(
            f"{fullname} moved to {target_name}; the old path will be removed in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return importlib.util.spec_from_loader(fullname, _AliasLoader(target_name))


def install() -> None:
    """Put the finder first on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedModuleFinder())
