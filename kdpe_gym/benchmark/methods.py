"""The method registry: every method the benchmark can evaluate, in every env family.

A method is one :class:`MethodSpec` row: its name (``--methods``), report label and order, its
family, whether it is stochastic (repeated with different seeds, as the DP baseline), and the
builder that turns the run's settings into an agent (``"module:function"``, called with an
:class:`~kdpe_gym.contracts.agent.AgentContext`). Adding a method is adding a row here, or
calling :func:`register_method` from a plug-in module named by ``kdpe-gym bench --plugins``.
Builders are strings, so this table imports none of the methods' code.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from kdpe_gym.contracts.agent import Agent, AgentContext
from kdpe_gym.errors import InputError
from kdpe_gym.registry import GRASPING, MANIPULATION, RETRIEVAL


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
        description: one line for the README and ``--help``.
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


_SELECTION = "kdpe_gym.wrappers.agents:build_selection_policy"
_GRASP = "kdpe_gym.grasping.agents"
_COMPLETION = "kdpe_gym.completion.agents"
_RETRIEVAL = "kdpe_gym.retrieval.methods"

METHODS: dict[str, MethodSpec] = {
    spec.name: spec
    for spec in (
        MethodSpec(
            "dp",
            "DP",
            MANIPULATION,
            _SELECTION,
            stochastic=True,
            description="a uniformly random member of the population (the baseline)",
        ),
        MethodSpec(
            "kdpe",
            "KDPE",
            MANIPULATION,
            _SELECTION,
            min_population=2,
            description="highest kernel density of the last executed action",
        ),
        MethodSpec(
            "tr-kdpe",
            "Tr-KDPE",
            MANIPULATION,
            _SELECTION,
            min_population=2,
            description="highest Markov trajectory density over the executed actions",
        ),
        MethodSpec(
            "kdpe-ood",
            "KDPE-OOD",
            MANIPULATION,
            _SELECTION,
            min_population=2,
            description="lowest density (the outlier ablation)",
        ),
        MethodSpec(
            "kdpe-dir",
            "KDPE-Dir",
            MANIPULATION,
            _SELECTION,
            min_population=2,
            description="KDPE over the direction of the executed motion (removes the "
            "displacement bias; beyond the thesis)",
        ),
        MethodSpec(
            "oracle",
            "Oracle",
            GRASPING,
            f"{_GRASP}:build_oracle",
            artifact="none",
            privileged=True,
            description="planner on the ground-truth cloud (upper bound)",
        ),
        MethodSpec(
            "partial",
            "Partial view",
            GRASPING,
            f"{_GRASP}:build_partial",
            artifact="none",
            description="planner on the observed partial cloud",
        ),
        MethodSpec(
            "varley",
            "Varley et al.",
            GRASPING,
            f"{_COMPLETION}:build_varley",
            artifact="method",
            privileged=True,
            description="voxel completion (Varley et al. 2017), then the planner",
        ),
        MethodSpec(
            "usn",
            "USN",
            GRASPING,
            f"{_COMPLETION}:build_usn",
            artifact="method",
            privileged=True,
            description="Monte-Carlo dropout voxel completion (Lundell et al. 2019)",
        ),
        MethodSpec(
            "hyper",
            "HyperCompletion",
            GRASPING,
            f"{_COMPLETION}:build_hyper",
            artifact="method",
            privileged=True,
            description="hypernetwork implicit completion (the thesis), then the planner",
        ),
        MethodSpec(
            "hyper-confidence",
            "HyperCompletion + confidence",
            GRASPING,
            f"{_COMPLETION}:build_hyper_confidence",
            artifact="method",
            privileged=True,
            description="as hyper, candidates scored by the completion's confidence",
        ),
        MethodSpec(
            "text-coarse",
            "Coarse",
            RETRIEVAL,
            f"{_RETRIEVAL}:build_text_coarse",
            description="the concept replaced by its coarse description (k = 0)",
        ),
        MethodSpec(
            "text-discriminative",
            "Discriminative",
            RETRIEVAL,
            f"{_RETRIEVAL}:build_text_discriminative",
            description="the concept replaced by its discriminative description",
        ),
        MethodSpec(
            "text-rich",
            "Rich",
            RETRIEVAL,
            f"{_RETRIEVAL}:build_text_rich",
            description="the concept replaced by its rich description",
        ),
        MethodSpec(
            "image",
            "Image",
            RETRIEVAL,
            f"{_RETRIEVAL}:build_image",
            description="mean support-image embedding of the query's concepts",
        ),
        MethodSpec(
            "image-text",
            "Image + text",
            RETRIEVAL,
            f"{_RETRIEVAL}:build_image_text",
            description="image and context-text embeddings mixed (alpha = 0.5)",
        ),
        MethodSpec(
            "token",
            "Learned token",
            RETRIEVAL,
            f"{_RETRIEVAL}:build_token",
            description="a pseudo-token per concept learned from its support images",
        ),
    )
}
"""Every method by name, in report order within each family."""


def register_method(spec: MethodSpec) -> None:
    """Add a method (from a plug-in module); registering the same row again is a no-op."""
    existing = METHODS.get(spec.name)
    if existing is not None and existing != spec:
        raise ValueError(f"method {spec.name!r} is already registered as {existing}")
    METHODS[spec.name] = spec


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
