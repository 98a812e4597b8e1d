"""How an env family declares itself to the benchmark: its methods, its report, its env
defaults and the run settings that apply to it.

Each family package has a ``family.py`` whose ``FAMILY`` is a :class:`FamilySpec`; the
registry's :data:`~kdpe_gym.registry.FAMILY_DECLARATIONS` names those modules, and the
benchmark finds every family through it. A plug-in adds a family with :func:`register_family`
and its methods with :func:`register_method`. Everything here is declarations and strings:
importing it imports no simulator, model or family code.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Protocol

from kdpe_gym.contracts.agent import Agent, AgentContext
from kdpe_gym.errors import InputError
from kdpe_gym.registry import FAMILY_DECLARATIONS, MANIPULATION, env_spec


@dataclass(frozen=True)
class MethodSpec:
    """One method of the benchmark.

    Attributes:
        name: the ``--methods`` name and the records' ``method``.
        label: the name in reports (``"Tr-KDPE"``).
        family: the env family it runs on.
        builder: ``"module:function"``; ``function(context: AgentContext) -> Agent``.
        stochastic: repeated ``--repeats`` times with different seeds (the DP baseline);
            deterministic methods run once.
        artifact: what the method evaluates: ``"column"`` (the column's checkpoint, e.g. a
            diffusion policy), ``"method"`` (its own, from ``--artifacts NAME=PATH``: a
            completion model) or ``"none"`` (an oracle, a planner on the raw view).
        privileged: builds with the in-process env (``AgentContext.env``), e.g. an oracle that
            reads the ground truth, or a method that scores itself against it; the runner then
            keeps the env in the agent's process.
        min_population: the smallest population the method accepts (KDE methods: 2).
        description: one line for the docs and ``--help``.
    """

    name: str
    label: str
    family: str
    builder: str
    stochastic: bool = False
    artifact: str = "column"
    privileged: bool = False
    min_population: int = 1
    description: str = ""

    def build(self, context: AgentContext) -> Agent:
        """Import the builder and make the agent."""
        module, _, function = self.builder.partition(":")
        factory: Callable[[AgentContext], Agent] = getattr(
            importlib.import_module(module), function
        )
        return factory(context)


class RunSettings(Protocol):
    """What a family's hooks read of a benchmark run (a ``BenchConfig`` satisfies it)."""

    perturbed: bool
    obs_mode: str
    max_steps: int | None
    mh_horizon: bool
    population: int


class FamilyHooks:
    """A family's say in how the benchmark runs its envs; the defaults suit a family whose
    tasks are plain ``kdpe_gym/<Task>-v0`` ids with no run settings of their own.

    A family overrides what it needs (the manipulation family: the colour-shifted twin ids,
    the observation mode, the ``mh`` horizon, its report columns).
    """

    def env_id(self, task: str, settings: RunSettings) -> str:
        """The env id of a task name of this family."""
        return f"kdpe_gym/{task}-v0"

    def env_kwargs(self, env_ids: list[str], settings: RunSettings) -> dict[str, Any]:
        """Extra ``gym.make`` keyword arguments of this family's envs in this run."""
        return {}

    def max_steps(self, quality: str, env_id: str, settings: RunSettings) -> int | None:
        """The horizon of a column's episodes (``None``: the registered one)."""
        return settings.max_steps

    def column_label(self, record: dict[str, Any]) -> str:
        """The report column of a record."""
        return f"{record['task']} {record['quality']}"

    def settings_lines(self, settings: RunSettings) -> list[str]:
        """Lines of the report's settings section about this family's own run settings."""
        return []

    def options(self, settings: RunSettings, family: str) -> Any:
        """The family's typed options read from a run's settings, validated: one
        :class:`~kdpe_gym.errors.InputError` line per setting that is wrong or does not apply
        (``None`` for a family with no options of its own)."""
        if settings.perturbed:
            raise InputError(
                f"--perturbed (the colour-shifted twin) applies to manipulation tasks, not to "
                f"{family} tasks: leave it out"
            )
        return None

    def check(self, settings: RunSettings, family: str) -> None:
        """Refuse run settings that do not apply to this family (one line each)."""
        self.options(settings, family)


@dataclass(frozen=True)
class FamilySpec:
    """One env family as the benchmark sees it.

    Attributes:
        name: the family (``registry.FAMILIES`` or a plug-in's).
        report_module: the module with ``RECORD_INFO_KEYS`` (the keys of the env's final
            ``info`` copied into every record), ``report_markdown(records)`` and
            ``report_plots(records, out_dir)``.
        default_methods: methods run when ``--methods`` is not given.
        env_kwargs: ``gym.make`` keyword arguments every env of the family gets in a benchmark.
        videos: its envs render rollout videos (``render_mode="rgb_array"``) when asked.
        methods: the family's methods, in report order.
        hooks: ``"module:Class"`` of its :class:`FamilyHooks` (``""``: the defaults).
    """

    name: str
    report_module: str
    default_methods: tuple[str, ...]
    env_kwargs: tuple[tuple[str, Any], ...] = ()
    videos: bool = True
    methods: tuple[MethodSpec, ...] = ()
    hooks: str = ""

    def report(self) -> ModuleType:
        """The imported report module."""
        return importlib.import_module(self.report_module)

    def record_info_keys(self) -> tuple[str, ...]:
        """The final-``info`` keys each record of this family carries."""
        return tuple(getattr(self.report(), "RECORD_INFO_KEYS", ()))

    def behaviour(self) -> FamilyHooks:
        """The family's hooks (the defaults when it declares none)."""
        if not self.hooks:
            return FamilyHooks()
        module, _, name = self.hooks.partition(":")
        return getattr(importlib.import_module(module), name)()


class _DeclaredRegistry(dict):
    """A name → row table that imports the families' declaration modules on first use, so that
    importing a ``family.py`` (which imports this module) never runs into itself."""

    def _ready(self) -> None:
        _load_declared_families()

    def __getitem__(self, key):
        self._ready()
        return super().__getitem__(key)

    def __contains__(self, key: object) -> bool:
        self._ready()
        return super().__contains__(key)

    def __iter__(self):
        self._ready()
        return super().__iter__()

    def __len__(self) -> int:
        self._ready()
        return super().__len__()

    def __repr__(self) -> str:
        self._ready()
        return super().__repr__()

    def __eq__(self, other: object) -> bool:
        self._ready()
        return super().__eq__(other)

    __hash__ = None  # type: ignore[assignment]

    def get(self, key, default=None):
        """``dict.get`` after the declared families are loaded."""
        self._ready()
        return super().get(key, default)

    def keys(self):
        """``dict.keys`` after the declared families are loaded."""
        self._ready()
        return super().keys()

    def values(self):
        """``dict.values`` after the declared families are loaded."""
        self._ready()
        return super().values()

    def items(self):
        """``dict.items`` after the declared families are loaded."""
        self._ready()
        return super().items()


FAMILY_SPECS: dict[str, FamilySpec] = _DeclaredRegistry()
"""Every family by name (the registry's, then plug-ins')."""

METHODS: dict[str, MethodSpec] = _DeclaredRegistry()
"""Every method by name, in report order within each family."""

_PLUGIN_ENV_FAMILIES: dict[str, str] = {}
_LOADING = {"started": False}


def register_method(spec: MethodSpec) -> None:
    """Add a method (from a plug-in module); registering the same row again is a no-op."""
    _load_declared_families()
    existing = dict.get(METHODS, spec.name)
    if existing is not None and existing != spec:
        raise ValueError(f"method {spec.name!r} is already registered as {existing}")
    dict.__setitem__(METHODS, spec.name, spec)


def register_family(spec: FamilySpec, env_ids: tuple[str, ...] = ()) -> None:
    """Add a family (and its methods) and the env ids that belong to it."""
    _load_declared_families()
    dict.__setitem__(FAMILY_SPECS, spec.name, spec)
    for method in spec.methods:
        register_method(method)
    for env_id in env_ids:
        _PLUGIN_ENV_FAMILIES[env_id] = spec.name


def _load_declared_families() -> None:
    """Register the families of ``registry.FAMILY_DECLARATIONS`` (once, on first use)."""
    if _LOADING["started"]:
        return
    _LOADING["started"] = True
    for module in FAMILY_DECLARATIONS.values():
        register_family(importlib.import_module(module).FAMILY)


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


def method_spec(name: str) -> MethodSpec:
    """The row of ``name``; an :class:`InputError` lists the known methods."""
    try:
        return METHODS[name]
    except KeyError:
        raise InputError(f"unknown method {name!r}; known methods: {', '.join(METHODS)}") from None


def methods_of(family: str) -> list[str]:
    """The names of a family's methods, in report order."""
    return [name for name, spec in METHODS.items() if spec.family == family]


def method_order(names: set[str] | list[str]) -> list[str]:
    """``names`` in registry order (unregistered names last, sorted)."""
    known = [n for n in METHODS if n in names]
    return known + sorted(set(names) - set(METHODS))


def method_label(name: str) -> str:
    """The report label of a method (its name when unregistered)."""
    spec = METHODS.get(name)
    return spec.label if spec else name


def import_plugins(modules: tuple[str, ...] | list[str]) -> None:
    """Import plug-in modules (they register methods, families and env ids as a side effect)."""
    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError as err:
            raise InputError(f"cannot import plug-in module {module!r}: {err}") from err
