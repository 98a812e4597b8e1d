"""The env families as the benchmark sees them: each family's declaration (its ``family.py``,
found through ``registry.FAMILY_DECLARATIONS``), plug-ins' families, and which family an env id
belongs to. The engine reads a family only through its :class:`FamilySpec` and
:class:`FamilyHooks`."""

from kdpe_gym.contracts.family import (
    FAMILY_SPECS,
    FamilyHooks,
    FamilySpec,
    family_for_env,
    family_spec,
    register_family,
)

__all__ = [
    "FAMILY_SPECS",
    "FamilyHooks",
    "FamilySpec",
    "family_for_env",
    "family_spec",
    "register_family",
]
