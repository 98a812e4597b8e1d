"""What a benchmark run evaluates: tasks, checkpoints, methods, seeds and sampler settings.

A :class:`BenchConfig` fully determines a run's records (apart from wall times): the same
config gives the same episodes, scenes, noise and choices, whichever executor runs them.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kdpe_gym.selection import SELECTORS

STOCHASTIC_METHODS = frozenset({"dp"})


@dataclass(frozen=True)
class CheckpointSpec:
    """One policy to evaluate: the task it was trained for, a quality label, its path."""

    task: str
    quality: str
    path: str

    @property
    def column(self) -> str:
        """The report column: ``"Lift ph"``."""
        return f"{self.task} {self.quality}"


def parse_checkpoints(text: str, tasks: list[str]) -> list[CheckpointSpec]:
    """Parse ``--checkpoints``: comma-separated ``TASK/QUALITY=PATH`` (or ``QUALITY=PATH`` when
    there is a single task, or a bare ``PATH`` with quality ``"-"``)."""
    specs = []
    for item in [s.strip() for s in text.split(",") if s.strip()]:
        label, sep, path = item.partition("=")
        if not sep:
            label, path = "", item
        task, slash, quality = label.rpartition("/")
        if not slash:
            if len(tasks) != 1:
                raise ValueError(
                    f"checkpoint {item!r} names no task but --tasks has {len(tasks)}; "
                    "write it as TASK/QUALITY=PATH"
                )
            task = tasks[0]
        if task not in tasks:
            raise ValueError(f"checkpoint {item!r} is for task {task!r}, not in --tasks {tasks}")
        specs.append(CheckpointSpec(task=task, quality=quality or "-", path=path))
    if not specs:
        raise ValueError("no checkpoints given: pass --checkpoints TASK/QUALITY=PATH[,...]")
    return specs


@dataclass(frozen=True)
class SamplerSpec:
    """Denoising at evaluation time: ``"ddim:10"`` or ``"ddpm:100"``."""

    scheduler: str = "DDIM"
    steps: int = 10

    @classmethod
    def parse(cls, text: str) -> SamplerSpec:
        """Parse ``SCHEDULER:STEPS``."""
        name, _, steps = text.partition(":")
        name = name.upper()
        if name not in ("DDIM", "DDPM") or not steps.isdigit() or int(steps) < 1:
            raise ValueError(f"--sampler must look like ddim:10 or ddpm:100, got {text!r}")
        return cls(scheduler=name, steps=int(steps))

    def __str__(self) -> str:
        return f"{self.scheduler.lower()}:{self.steps}"


@dataclass(frozen=True)
class BenchConfig:
    """Everything that determines a benchmark run's results.

    Attributes:
        tasks: task names (``"Lift"`` → env id ``kdpe_gym/Lift-v0``) or full env ids
            (any id with ``/`` or ``:``, e.g. ``"my_pkg.envs:MyTask-v0"``).
        checkpoints: the policies, each bound to one task.
        methods: selection methods, any of ``dp``, ``kdpe``, ``tr-kdpe``, ``kdpe-ood``.
        episodes: rollouts per (checkpoint, method, repeat); episode i uses env seed
            ``base_seed + i`` for every method.
        repeats: repetitions of stochastic selectors (the DP baseline) with different selector
            seeds; deterministic selectors run once.
        population: trajectories sampled per decision (N).
        perturbed: evaluate on the colour-shifted twin of each task.
        sampler: the denoising scheduler and steps.
        max_steps: episode horizon override (``None`` keeps each task's default).
        obs_mode: the env observation mode the checkpoints were trained on.
        base_seed: seed of episode 0.
        videos: rollout videos recorded per (checkpoint, method), from repeat 0.
        device: torch device for the policies.
        threads: torch CPU threads for policy inference, set identically by every executor
            so floating-point reductions, and hence records, agree bit for bit.
        env_kwargs: extra keyword arguments for ``gym.make``.
    """

    tasks: tuple[str, ...]
    checkpoints: tuple[CheckpointSpec, ...]
    methods: tuple[str, ...] = ("dp", "kdpe", "tr-kdpe", "kdpe-ood")
    episodes: int = 100
    repeats: int = 3
    population: int = 100
    perturbed: bool = False
    sampler: SamplerSpec = field(default_factory=SamplerSpec)
    max_steps: int | None = None
    obs_mode: str = "low_dim"
    base_seed: int = 100_000
    videos: int = 1
    device: str = "cpu"
    threads: int = 2
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [m for m in self.methods if m not in SELECTORS]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; choose among {sorted(SELECTORS)}")
        if self.episodes < 1 or self.repeats < 1 or self.population < 1:
            raise ValueError("episodes, repeats and population must all be at least 1")
        if self.population < 2 and set(self.methods) - STOCHASTIC_METHODS:
            raise ValueError("KDE methods need --population >= 2 (the thesis uses 100)")

    def repeats_for(self, method: str) -> int:
        """How many times ``method`` is run on every episode."""
        return self.repeats if method in STOCHASTIC_METHODS else 1

    def env_id(self, task: str) -> str:
        """The registered env id of ``task`` for this run's variant."""
        if "/" in task or ":" in task:
            return task
        suffix = "-ColorShift-v0" if self.perturbed else "-v0"
        return f"kdpe_gym/{task}{suffix}"

    @property
    def variant(self) -> str:
        """``"colorshift"`` or ``"standard"``."""
        return "colorshift" if self.perturbed else "standard"

    def to_json(self) -> dict[str, Any]:
        """A JSON-safe dict (stored in the run directory, compared on resume)."""
        out = dataclasses.asdict(self)
        out["sampler"] = str(self.sampler)
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> BenchConfig:
        """Inverse of :meth:`to_json`."""
        data = dict(data)
        data["tasks"] = tuple(data["tasks"])
        data["methods"] = tuple(data["methods"])
        data["checkpoints"] = tuple(CheckpointSpec(**c) for c in data["checkpoints"])
        data["sampler"] = SamplerSpec.parse(data["sampler"])
        return cls(**data)

    def save(self, path: Path) -> None:
        """Write the config as JSON, atomically."""
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=2, sort_keys=True))
        tmp.replace(path)


PRESETS: dict[str, dict[str, Any]] = {
    # The thesis' protocol (Table 8.1): for GPU machines.
    "paper": {
        "episodes": 100,
        "repeats": 3,
        "population": 100,
        "sampler": SamplerSpec("DDPM", 100),
        "obs_mode": "image",
        "videos": 2,
    },
    # A CPU-sized run: fewer episodes, a smaller population, DDIM with 10 steps.
    "quick": {
        "episodes": 20,
        "repeats": 3,
        "population": 16,
        "sampler": SamplerSpec("DDIM", 10),
        "obs_mode": "low_dim",
        "videos": 1,
    },
}
