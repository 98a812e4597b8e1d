"""KDPE's selection core: action layouts, the manifold-aware kernel, the selectors (the
thesis' four and a direction-only KDPE) and the diagnostics of a choice (displacement,
gripper mode).

Selectors know nothing about environments or models: they take a population of sampled
trajectories (numpy or torch, any device) and return which one to execute and why.
"""

from kdpe_gym.selection.diagnostics import (
    DisplacementDiagnostic,
    displacement_diagnostic,
    member_displacements,
)
from kdpe_gym.selection.gripper_modes import (
    GripperModeDiagnostic,
    gripper_mode_diagnostic,
    member_closes,
)
from kdpe_gym.selection.kernel import Bandwidths, density, log_density, log_kernel
from kdpe_gym.selection.layout import ActionLayout, ArmLayout, RotationRepr
from kdpe_gym.selection.selectors import (
    SELECTORS,
    DirectionKDPESelector,
    KDPEOODSelector,
    KDPESelector,
    Selection,
    Selector,
    TrKDPESelector,
    UniformSelector,
    make_selector,
    trajectory_log_density,
)

__all__ = [
    "SELECTORS",
    "ActionLayout",
    "ArmLayout",
    "Bandwidths",
    "DirectionKDPESelector",
    "DisplacementDiagnostic",
    "GripperModeDiagnostic",
    "KDPEOODSelector",
    "KDPESelector",
    "RotationRepr",
    "Selection",
    "Selector",
    "TrKDPESelector",
    "UniformSelector",
    "density",
    "displacement_diagnostic",
    "gripper_mode_diagnostic",
    "log_density",
    "log_kernel",
    "make_selector",
    "member_closes",
    "member_displacements",
    "trajectory_log_density",
]
