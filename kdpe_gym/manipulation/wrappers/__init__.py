"""Policy wrappers: population samplers joined with selectors (DP, KDPE, Tr-KDPE, KDPE-OOD).

``from kdpe_gym.manipulation.wrappers import KDPEPolicy`` works, but lazily (PEP 562): the policy
modules
(and LeRobot, torch) are imported on first access to one of their names, so
``import kdpe_gym.manipulation.wrappers`` alone stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from kdpe_gym.manipulation.wrappers.observations import LayoutMismatchError, ObservationAdapter
    from kdpe_gym.manipulation.wrappers.policies import (
        DPPolicy,
        KDPEOODPolicy,
        KDPEPolicy,
        SelectionPolicy,
        TrKDPEPolicy,
    )
    from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler

_EXPORTS: dict[str, str] = {
    "SelectionPolicy": "kdpe_gym.manipulation.wrappers.policies",
    "DPPolicy": "kdpe_gym.manipulation.wrappers.policies",
    "KDPEPolicy": "kdpe_gym.manipulation.wrappers.policies",
    "TrKDPEPolicy": "kdpe_gym.manipulation.wrappers.policies",
    "KDPEOODPolicy": "kdpe_gym.manipulation.wrappers.policies",
    "DiffusionPopulationSampler": "kdpe_gym.manipulation.wrappers.sampler",
    "ObservationAdapter": "kdpe_gym.manipulation.wrappers.observations",
    "LayoutMismatchError": "kdpe_gym.manipulation.wrappers.observations",
}
"""Public name -> the module defining it."""

__all__ = [
    "DPPolicy",
    "DiffusionPopulationSampler",
    "KDPEOODPolicy",
    "KDPEPolicy",
    "LayoutMismatchError",
    "ObservationAdapter",
    "SelectionPolicy",
    "TrKDPEPolicy",
]


def __getattr__(name: str) -> Any:
    """Import the module defining ``name`` on first access (PEP 562) and cache the value."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's own names plus the lazily exported ones."""
    return sorted({*globals(), *_EXPORTS})
