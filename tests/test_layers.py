"""The package's layers only import downward, and no two packages import each other.

Every ``kdpe_gym`` module belongs to exactly one layer of :data:`LAYERS`; it may import modules
of its own layer or of a lower one, never of a higher one, whether at the top of the file or
inside a function. There are no exempt roles: a family's report and its command modules sit in
the family's own layers. The benchmark engine finds the families through the registry's
declaration table (a string per family), so it imports none of them.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "kdpe_gym"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("registry",),
    ("lazy_exports", "moved_modules", "seeding", "rendering", "statistics", "geometry", "commands"),
    ("selection",),
    ("contracts",),
    ("retrieval.datasets", "retrieval.metrics", "retrieval.synthetic"),
    (
        "manipulation.envs",
        "grasping.camera",
        "grasping.gripper",
        "grasping.objects",
        "grasping.scene",
        "grasping.splits",
        "grasping.views",
        "grasping.execution",
        "grasping.env",
        "retrieval.env",
        "retrieval.ceilings",
    ),
    ("manipulation.datasets", "grasping.planner"),
    ("grasping.agents", "manipulation.policies", "retrieval.embedders"),
    ("grasping.completion", "manipulation.training", "retrieval.methods"),
    ("manipulation.wrappers",),
    ("grasping.success", "grasping.report", "manipulation.report", "retrieval.report"),
    ("grasping", "manipulation", "retrieval"),
    ("viz",),
    ("benchmark",),
    ("main_job", "cli", "__main__"),
)
"""Lowest first; a name is a dotted prefix below ``kdpe_gym`` (the longest match wins). A
family's package itself (its ``__init__``, ``family.py``, ``commands.py``) sits above its parts."""


def layer_of(module: str) -> int:
    """The layer of ``kdpe_gym.x.y`` (the longest matching prefix wins)."""
    parts = module.split(".")[1:]
    best, best_len = None, -1
    for i, names in enumerate(LAYERS):
        for name in names:
            prefix = name.split(".")
            if parts[: len(prefix)] == prefix and len(prefix) > best_len:
                best, best_len = i, len(prefix)
    assert best is not None, f"{module} is in no layer: add it to LAYERS"
    return best


def imports_of(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
        elif isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
    return [n for n in names if n == "kdpe_gym" or n.startswith("kdpe_gym.")]


def test_every_import_goes_down_or_sideways() -> None:
    violations = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if module.endswith(".__init__"):
            module = module[: -len(".__init__")]
        if module == "kdpe_gym":
            continue
        own = layer_of(module)
        for target in imports_of(path):
            if target == "kdpe_gym":
                continue
            if layer_of(target) > own:
                violations.append(f"{module} (layer {own}) imports {target} ({layer_of(target)})")
    assert not violations, "\n".join(violations)


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        out[module.removesuffix(".__init__")] = path
    return out


def _package_of(module: str, modules: dict[str, Path]) -> str:
    path = modules.get(module)
    if path is not None and path.name == "__init__.py":
        return module
    return module.rpartition(".")[0] or module


def test_no_import_cycle_between_packages() -> None:
    """Packages (folders) form no cycle, leaving aside a package and the folders inside it (a
    family's report reading its completion sub-package, which uses the family's planner)."""
    modules = _modules()
    edges: dict[str, set[str]] = defaultdict(set)
    for module, path in modules.items():
        source = _package_of(module, modules)
        for target in imports_of(path):
            if target not in modules:
                target = target.rpartition(".")[0]
            dest = _package_of(target, modules) if target in modules else target
            nested = dest.startswith(source + ".") or source.startswith(dest + ".")
            if dest != source and not nested and dest != "kdpe_gym":
                edges[source].add(dest)
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, trail: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                cycle.extend([*trail[trail.index(nxt) :], nxt] if nxt in trail else [node, nxt])
                return True
            if state.get(nxt) is None and visit(nxt, [*trail, nxt]):
                return True
        state[node] = 2
        return False

    for node in sorted(edges):
        if state.get(node) is None and visit(node, [node]):
            break
    assert not cycle, " -> ".join(cycle)


def test_the_benchmark_engine_names_no_family() -> None:
    """No module of ``kdpe_gym.benchmark`` imports a family or compares with a family's name."""
    families = ("manipulation", "grasping", "retrieval")
    offenders = []
    for path in sorted((PACKAGE / "benchmark").glob("*.py")):
        tree = ast.parse(path.read_text())
        for target in imports_of(path):
            if target.split(".")[1:2] and target.split(".")[1] in families:
                offenders.append(f"{path.name} imports {target}")
        for node in ast.walk(tree):
            if isinstance(node, ast.Compare):
                for const in ast.walk(node):
                    if isinstance(const, ast.Constant) and const.value in families:
                        offenders.append(f"{path.name}:{node.lineno} compares with {const.value!r}")
    assert not offenders, "\n".join(offenders)


def test_layer_lookup_examples() -> None:
    assert layer_of("kdpe_gym.grasping.env") > layer_of("kdpe_gym.retrieval.metrics")
    assert layer_of("kdpe_gym.grasping.report") < layer_of("kdpe_gym.benchmark.runner")
    assert layer_of("kdpe_gym.grasping.completion.report") == layer_of(
        "kdpe_gym.grasping.completion"
    )
    assert layer_of("kdpe_gym.manipulation.policies.normalization") < layer_of(
        "kdpe_gym.manipulation.training.trainer"
    )
    assert layer_of("kdpe_gym.manipulation.wrappers.sampler") > layer_of(
        "kdpe_gym.manipulation.policies.checkpoints"
    )
