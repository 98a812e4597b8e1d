"""Policy wrappers: population samplers joined with selectors (DP, KDPE, Tr-KDPE, KDPE-OOD).

``from kdpe_gym.manipulation.wrappers import KDPEPolicy`` works, but lazily (PEP 562): the policy
modules
(and LeRobot, torch) are imported on first access to one of their names, so
``import kdpe_gym.manipulation.wrappers`` alone stays cheap.
"""

from __future__ import annotations

from kdpe_gym.lazy_exports import lazy_exports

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
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
