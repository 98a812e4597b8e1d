"""What a benchmark run evaluates: tasks, checkpoints, methods, seeds and sampler settings.

A :class:`BenchConfig` fully determines a run's records (apart from wall times): the same
config gives the same episodes, scenes, noise and choices, whichever executor runs them.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kdpe_gym.benchmark.families import family_for_env, family_spec
from kdpe_gym.benchmark.methods import import_plugins, method_spec
from kdpe_gym.errors import InputError, MissingInputError

EnvKwargs = tuple[tuple[str, Any], ...]


def freeze_kwargs(kwargs: Any) -> EnvKwargs:
    """``{k: v}`` or pairs (lists after a JSON round trip) as a sorted tuple of pairs."""
    items = kwargs.items() if isinstance(kwargs, dict) else kwargs
    return tuple(sorted((str(k), tuple(v) if isinstance(v, list) else v) for k, v in items))


@dataclass(frozen=True)
class CheckpointSpec:
    """One report column: the task, a label, the artifact it evaluates, its env settings.

    For manipulation a column is a policy checkpoint (``Lift/ph=ckpt/lift_ph``: task Lift,
    quality ``ph``). For families whose methods bring their own artifact or none (grasping,
    retrieval), a column is a task under one setting of ``--sweep`` (``split=holdout_models``,
    ``shots=5``), with ``path`` empty.

    Attributes:
        task: task name or env id.
        quality: the label (the data quality for manipulation, the swept value otherwise).
        path: the checkpoint, or ``""`` when the column has none.
        env_kwargs: extra ``gym.make`` keyword arguments of this column.
    """

    task: str
    quality: str
    path: str
    env_kwargs: EnvKwargs = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "env_kwargs", freeze_kwargs(self.env_kwargs))

    @property
    def column(self) -> str:
        """The report column: ``"Lift ph"``."""
        return f"{self.task} {self.quality}"


ColumnSpec = CheckpointSpec
"""A report column (the name says what it is in every family)."""


def parse_checkpoints(text: str, tasks: list[str]) -> list[CheckpointSpec]:
    """Parse ``--checkpoints``: comma-separated ``TASK/QUALITY=PATH`` (or ``QUALITY=PATH`` when
    there is a single task, or a bare ``PATH`` with quality ``"-"``). Several checkpoints may
    share a ``TASK/QUALITY`` (training seeds: ``Lift/mh=ckpt/s0,Lift/mh=ckpt/s1``): they fill
    one report column, whose spread over them the report shows."""
    specs = []
    for item in [s.strip() for s in text.split(",") if s.strip()]:
        label, sep, path = item.partition("=")
        if not sep:
            label, path = "", item
        task, slash, quality = label.rpartition("/")
        if not slash:
            if len(tasks) != 1:
                raise InputError(
                    f"checkpoint {item!r} names no task but --tasks has {len(tasks)}; "
                    "write it as TASK/QUALITY=PATH"
                )
            task = tasks[0]
        if task not in tasks:
            raise InputError(f"checkpoint {item!r} is for task {task!r}, not in --tasks {tasks}")
        specs.append(CheckpointSpec(task=task, quality=quality or "-", path=path))
    if not specs:
        raise InputError("no checkpoints given: pass --checkpoints TASK/QUALITY=PATH[,...]")
    return specs


def parse_sweep(text: str | None) -> tuple[str, tuple[Any, ...]] | None:
    """Parse ``--sweep KEY=V1,V2,...`` (values read as JSON when they parse: ``shots=1,5``)."""
    if not text:
        return None
    key, sep, values = text.partition("=")
    items = [v.strip() for v in values.split(",") if v.strip()]
    if not sep or not key.strip() or not items:
        raise InputError(
            f"--sweep must look like KEY=V1,V2 (e.g. split=train,holdout_views), got {text!r}"
        )

    def value(v: str) -> Any:
        try:
            return json.loads(v)
        except json.JSONDecodeError:
            return v

    return key.strip(), tuple(value(v) for v in items)


def sweep_columns(
    tasks: list[str], sweep: tuple[str, tuple[Any, ...]] | None
) -> list[CheckpointSpec]:
    """Columns without checkpoints: one per task, or one per (task, swept value)."""
    if sweep is None:
        return [CheckpointSpec(task=t, quality="-", path="") for t in tasks]
    key, values = sweep
    return [
        CheckpointSpec(task=t, quality=f"{v}", path="", env_kwargs=((key, v),))
        for t in tasks
        for v in values
    ]


def parse_artifacts(text: str | None) -> tuple[tuple[str, str], ...]:
    """Parse ``--artifacts METHOD=PATH,...`` (the models of methods that bring their own)."""
    out = []
    for item in [s.strip() for s in (text or "").split(",") if s.strip()]:
        method, sep, path = item.partition("=")
        if not sep or not method or not path:
            raise InputError(f"--artifacts entries look like METHOD=PATH, got {item!r}")
        out.append((method, path))
    return tuple(out)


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
            raise InputError(f"--sampler must look like ddim:10 or ddpm:100, got {text!r}")
        return cls(scheduler=name, steps=int(steps))

    def __str__(self) -> str:
        return f"{self.scheduler.lower()}:{self.steps}"


@dataclass(frozen=True)
class BenchConfig:
    """Everything that determines a benchmark run's results, in any env family.

    The engine reads the generic fields; ``population``, ``perturbed``, ``sampler``,
    ``obs_mode`` and ``mh_horizon`` are the manipulation family's, read (and validated) by its
    declaration as ``ManipulationOptions``; another family refuses those that do not apply to
    it (``--perturbed``) in one line.

    Attributes:
        tasks: task names (``"Lift"`` → env id ``kdpe_gym/Lift-v0``) or full env ids
            (any id with ``/`` or ``:``, e.g. ``"my_pkg.envs:MyTask-v0"``).
        checkpoints: the report columns (for manipulation: the policies, each bound to one
            task; for other families: a task under one ``--sweep`` value).
        methods: method registry names (:mod:`kdpe_gym.benchmark.methods`), all of the tasks'
            family: ``dp``, ``kdpe``, ``tr-kdpe``, ``kdpe-ood`` for manipulation.
        episodes: episodes per (column, method, repeat); episode i uses env seed
            ``base_seed + i`` for every method.
        repeats: repetitions of stochastic methods (the DP baseline) with different seeds;
            deterministic methods run once.
        population: trajectories sampled per decision (N; diffusion methods).
        perturbed: evaluate on the colour-shifted twin of each task (manipulation).
        sampler: the denoising scheduler and steps (diffusion methods).
        max_steps: episode horizon override (``None``: each column's default, see
            :meth:`max_steps_for`).
        obs_mode: the env observation mode the checkpoints were trained on (manipulation).
        base_seed: seed of episode 0.
        videos: rollout videos recorded per (column, method), from repeat 0.
        device: torch device for the agents.
        threads: torch CPU threads for inference, set identically by every executor so
            floating-point reductions, and hence records, agree bit for bit.
        env_kwargs: extra keyword arguments for ``gym.make`` (every column).
        artifacts: ``(method, path)`` pairs: the models of methods that bring their own.
        options: extra agent settings handed to every builder (``shots``, ``alpha``, …).
        plugins: modules imported first in every process (they register methods, families,
            env ids: ``--plugins``).
        mh_horizon: evaluate ``mh`` columns at the task's thesis mh horizon (the registry's
            ``mh_horizon``) when ``max_steps`` is not given.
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
    artifacts: tuple[tuple[str, str], ...] = ()
    options: dict[str, Any] = field(default_factory=dict)
    plugins: tuple[str, ...] = ()
    mh_horizon: bool = False

    def __post_init__(self) -> None:
        import_plugins(self.plugins)
        if not self.methods:
            raise InputError("no methods given: pass --methods NAME[,NAME...]")
        specs = [method_spec(m) for m in self.methods]  # raises naming the known methods
        for task in self.tasks:
            self._check_task(task)
        if self.episodes < 1 or self.repeats < 1 or self.population < 1:
            raise InputError("episodes, repeats and population must all be at least 1")
        families = {self.family(c.task) for c in self.checkpoints}
        for family in sorted(families):
            family_spec(family).behaviour().check(self, family)
        for spec in specs:
            if families and spec.family not in families:
                raise InputError(
                    f"method {spec.name!r} runs on {spec.family} envs, but the tasks are "
                    f"{', '.join(sorted(families))}"
                )
            if self.population < spec.min_population:
                raise InputError(
                    f"{spec.name} needs --population >= {spec.min_population} "
                    "(it estimates a density over the population; the thesis uses 100)"
                )
            if spec.artifact == "method" and spec.name not in dict(self.artifacts):
                raise InputError(
                    f"method {spec.name!r} evaluates a model of its own: pass "
                    f"--artifacts {spec.name}=PATH"
                )
            if spec.artifact == "column":
                missing = [c.column for c in self.checkpoints if not c.path]
                if missing:
                    raise InputError(
                        f"method {spec.name!r} evaluates the column's checkpoint, but "
                        f"{', '.join(missing)} has none: pass --checkpoints TASK/QUALITY=PATH"
                    )

    def _check_task(self, task: str) -> None:
        import gymnasium as gym

        import kdpe_gym  # noqa: F401  (registers the ids)

        env_id = self.env_id(task)
        try:
            if ":" in env_id:  # "module:Id-v0", as gym.make accepts: the module registers it
                module, _, env_id = env_id.partition(":")
                importlib.import_module(module)
            gym.spec(env_id)
        except (gym.error.Error, ImportError):
            from kdpe_gym.registry import ENVS

            known = ", ".join(row.name for row in ENVS)
            raise InputError(
                f"unknown task {task!r} (no env {self.env_id(task)!r} is registered); known "
                f"tasks: {known}, or a full id registered by a --plugins module"
            ) from None

    def check_paths(self) -> None:
        """Refuse checkpoints and artifacts that do not exist (before anything runs)."""
        paths = [c.path for c in self.checkpoints if c.path] + [p for _, p in self.artifacts]
        for path in paths:
            if not path.startswith("open_clip:") and not Path(path).exists():
                raise MissingInputError(f"{path} does not exist (check --checkpoints/--artifacts)")

    def family(self, task: str) -> str:
        """The env family of ``task``."""
        return family_for_env(self.env_id(task))

    def repeats_for(self, method: str) -> int:
        """How many times ``method`` is run on every episode."""
        return self.repeats if method_spec(method).stochastic else 1

    def artifact_for(self, method: str, column: CheckpointSpec) -> str | None:
        """The artifact ``method`` evaluates in ``column`` (``None`` for methods without)."""
        kind = method_spec(method).artifact
        if kind == "column":
            return column.path
        if kind == "method":
            return dict(self.artifacts)[method]
        return None

    def env_id(self, task: str) -> str:
        """The registered env id of ``task`` for this run's variant."""
        return self.env_id_of(task, self.perturbed)

    @staticmethod
    def env_id_of(task: str, perturbed: bool = False) -> str:
        """The env id of ``task`` (a name or an id), colour-shifted when ``perturbed``."""
        if "/" in task or ":" in task:
            return task
        hooks = family_spec(family_for_env(f"kdpe_gym/{task}-v0")).behaviour()
        return hooks.env_id(task, _Perturbed(perturbed))

    def max_steps_for(self, column: CheckpointSpec) -> int | None:
        """The horizon of ``column``'s episodes, as its family decides (``--max-steps`` when
        given; ``None``: the registered default)."""
        env_id = self.env_id(column.task)
        hooks = family_spec(family_for_env(env_id)).behaviour()
        return hooks.max_steps(column.quality, env_id, self)

    @property
    def variant(self) -> str:
        """``"colorshift"`` or ``"standard"``."""
        return "colorshift" if self.perturbed else "standard"

    def agent_options(self) -> dict[str, Any]:
        """The settings every agent builder receives (``AgentContext.options``)."""
        return {
            "population": self.population,
            "scheduler": self.sampler.scheduler,
            "inference_steps": self.sampler.steps,
            "device": self.device,
            "threads": self.threads,
            **self.options,
        }

    def to_json(self) -> dict[str, Any]:
        """A JSON-safe dict (stored in the run directory, compared on resume)."""
        out = dataclasses.asdict(self)
        out["sampler"] = str(self.sampler)
        return json.loads(json.dumps(out))

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> BenchConfig:
        """Inverse of :meth:`to_json` (also reads run directories written before columns had
        env settings)."""
        data = dict(data)
        data["tasks"] = tuple(data["tasks"])
        data["methods"] = tuple(data["methods"])
        data["checkpoints"] = tuple(CheckpointSpec(**c) for c in data["checkpoints"])
        data["sampler"] = SamplerSpec.parse(data["sampler"])
        data["artifacts"] = tuple(tuple(a) for a in data.get("artifacts", ()))
        data["plugins"] = tuple(data.get("plugins", ()))
        return cls(**data)

    def save(self, path: Path) -> None:
        """Write the config as JSON, atomically."""
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=2, sort_keys=True))
        tmp.replace(path)


@dataclass(frozen=True)
class _Perturbed:
    """The one run setting a task's env id may depend on, before a config exists."""

    perturbed: bool
    obs_mode: str = "low_dim"
    max_steps: int | None = None
    mh_horizon: bool = False
    population: int = 1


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
