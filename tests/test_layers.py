"""The package's layers only import downward (README, Layout).

Every ``kdpe_gym`` module belongs to a layer; it may import modules of its own layer or of a
lower one, never of a higher one, whether at the top of the file or inside a function. Two
roles sit above their package: a family's ``report.py`` is part of the benchmark layer (the
benchmark calls it) and every ``commands.py`` is part of the command line.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "kdpe_gym"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("registry",),
    ("geometry",),
    ("selection",),
    ("contracts",),
    ("retrieval.datasets", "retrieval.metrics", "retrieval.synthetic"),
    ("envs",),
    ("datasets",),
    ("grasping", "policies", "retrieval.embedders"),
    ("completion", "training", "retrieval.methods", "retrieval"),
    ("wrappers",),
    ("viz",),
    ("benchmark", "report"),
    ("main_job", "cli", "commands", "__init__", "__main__"),
)
"""Lowest first; a name is a dotted prefix below ``kdpe_gym`` (or a role: report, commands)."""


def layer_of(module: str) -> int:
    """The layer of ``kdpe_gym.x.y`` (the longest matching prefix or role wins)."""
    parts = module.split(".")[1:]
    if parts and parts[-1] in ("report", "commands"):
        role = parts[-1]
        return next(i for i, names in enumerate(LAYERS) if role in names)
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


def test_layer_lookup_examples() -> None:
    assert layer_of("kdpe_gym.envs.grasping.env") > layer_of("kdpe_gym.retrieval.metrics")
    assert layer_of("kdpe_gym.grasping.report") == layer_of("kdpe_gym.benchmark.runner")
    assert layer_of("kdpe_gym.policies.normalization") < layer_of("kdpe_gym.training.trainer")
    assert layer_of("kdpe_gym.wrappers.sampler") > layer_of("kdpe_gym.policies.checkpoints")
