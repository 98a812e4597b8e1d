"""What the benchmark does differently per env family: record keys, report layout, env kwargs.

Each family names a report module (``report_module``) that defines ``RECORD_INFO_KEYS`` (the
keys of the env's final ``info`` copied into every episode record), ``report_markdown(records)``
and ``report_plots(records, out_dir)``. The manipulation family's is
:mod:`kdpe_gym.benchmark.manipulation_report` (the thesis' Table 8.1). Plug-ins add a family
with :func:`register_family` and map their env ids to it.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from kdpe_gym.errors import InputError
from kdpe_gym.registry import GRASPING, MANIPULATION, RETRIEVAL, env_spec


@dataclass(frozen=True)
class FamilySpec:
    """One env family as the benchmark sees it.

    Attributes:
        name: the family (``registry.FAMILIES`` or a plug-in's).
        report_module: the module with ``RECORD_INFO_KEYS``, ``report_markdown`` and
            ``report_plots``.
        default_methods: methods run when ``--methods`` is not given.
        env_kwargs: ``gym.make`` keyword arguments every env of the family gets in a benchmark.
        videos: its envs render rollout videos (``render_mode="rgb_array"``) when asked.
    """

    name: str
    report_module: str
    default_methods: tuple[str, ...]
    env_kwargs: tuple[tuple[str, Any], ...] = ()
    videos: bool = True

    def report(self) -> ModuleType:
        """The imported report module."""
        return importlib.import_module(self.report_module)

    def record_info_keys(self) -> tuple[str, ...]:
        """The final-``info`` keys each record of this family carries."""
        return tuple(getattr(self.report(), "RECORD_INFO_KEYS", ()))


FAMILY_SPECS: dict[str, FamilySpec] = {
    MANIPULATION: FamilySpec(
        MANIPULATION,
        "kdpe_gym.benchmark.manipulation_report",
        ("dp", "kdpe", "tr-kdpe", "kdpe-ood"),
        (("action_mode", "abs_rot6d"),),
    ),
    GRASPING: FamilySpec(GRASPING, "kdpe_gym.benchmark.grasping_report", ("oracle", "partial")),
    RETRIEVAL: FamilySpec(
        RETRIEVAL,
        "kdpe_gym.retrieval.report",
        ("text-coarse", "text-discriminative", "text-rich", "image", "image-text", "token"),
        videos=False,
    ),
}
"""Every family by name."""

_PLUGIN_ENV_FAMILIES: dict[str, str] = {}


def register_family(spec: FamilySpec, env_ids: tuple[str, ...] = ()) -> None:
    """Add a family (from a plug-in) and the env ids that belong to it."""
    FAMILY_SPECS[spec.name] = spec
    for env_id in env_ids:
        _PLUGIN_ENV_FAMILIES[env_id] = spec.name


def family_for_env(env_id: str) -> str:
    """The family of an env id: a plug-in's mapping, the registry's row, else manipulation
    (a foreign robosuite-style id given in full)."""
    bare = env_id.partition(":")[2] or env_id  # "module:Id-v0" as gym.make accepts it
    for key in (env_id, bare):
        if key in _PLUGIN_ENV_FAMILIES:
            return _PLUGIN_ENV_FAMILIES[key]
    try:
        return env_spec(env_id).family
    except InputError:
        return MANIPULATION


def family_spec(name: str) -> FamilySpec:
    """The row of family ``name``."""
    try:
        return FAMILY_SPECS[name]
    except KeyError:
        raise InputError(f"unknown env family {name!r}; known: {', '.join(FAMILY_SPECS)}") from None
