"""Lazy public names for package ``__init__`` modules (PEP 562).

Every family package exports its public names this one way: a table of name → defining module,
``__all__`` from it, and the module imported on first access. ``import kdpe_gym.grasping``
therefore stays cheap (no MuJoCo, torch or LeRobot until a name that needs them is used), and
``from kdpe_gym.grasping import plan_grasps`` works as an eager import would.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` exporting ``exports`` (name → module)."""
    namespace = importlib.import_module(package).__dict__

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *exports})

    return __getattr__, __dir__
