"""The manipulation family declared to the benchmark: Diffusion Policy with DP / KDPE / Tr-KDPE
/ KDPE-OOD / KDPE-Dir selection on the robosuite tasks, reported as Table 8.1."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from kdpe_gym.contracts.family import FamilyHooks, FamilySpec, MethodSpec, RunSettings
from kdpe_gym.errors import InputError
from kdpe_gym.registry import MANIPULATION, TaskSpec, env_spec

OBS_MODES = ("low_dim", "image", "both")
"""The env observation modes a policy can be evaluated on (``--obs-mode``)."""


@dataclass(frozen=True)
class ManipulationOptions:
    """The manipulation family's run settings, validated.

    Attributes:
        population: trajectories sampled per decision (``--population``; N).
        sampler: the denoising scheduler and steps (``--sampler``, e.g. ``ddim:10``).
        obs_mode: the env observation mode the checkpoints were trained on (``--obs-mode``).
        perturbed: evaluate on the colour-shifted twins (``--perturbed``).
        mh_horizon: ``mh`` columns at the task's thesis mh horizon (``--no-mh-horizon`` off).
        max_steps: one horizon for every column (``--max-steps``), or ``None``.
    """

    population: int
    sampler: str
    obs_mode: str
    perturbed: bool
    mh_horizon: bool
    max_steps: int | None

    def __post_init__(self) -> None:
        if self.population < 1:
            raise InputError(f"--population must be at least 1, got {self.population}")
        if self.obs_mode not in OBS_MODES:
            raise InputError(
                f"--obs-mode must be one of {', '.join(OBS_MODES)}, got {self.obs_mode!r}"
            )
        if self.max_steps is not None and self.max_steps < 1:
            raise InputError(f"--max-steps must be at least 1, got {self.max_steps}")

    @classmethod
    def of(cls, settings: RunSettings) -> ManipulationOptions:
        """The options of a run (a ``BenchConfig`` or anything with its fields)."""
        return cls(
            population=int(settings.population),
            sampler=str(getattr(settings, "sampler", "")),
            obs_mode=str(settings.obs_mode),
            perturbed=bool(settings.perturbed),
            mh_horizon=bool(settings.mh_horizon),
            max_steps=settings.max_steps,
        )


_SELECTION = "kdpe_gym.manipulation.wrappers.agents:build_selection_policy"


class ManipulationHooks(FamilyHooks):
    """Colour-shifted twins (``--perturbed``), the observation mode the policies were trained
    on (``--obs-mode``), the thesis' ``mh`` horizon (``--mh-horizon``) and report columns that
    name the variant."""

    def options(self, settings: RunSettings, family: str = MANIPULATION) -> ManipulationOptions:
        """The run's :class:`ManipulationOptions` (validated)."""
        return ManipulationOptions.of(settings)

    def env_id(self, task: str, settings: RunSettings) -> str:
        """``kdpe_gym/<Task>-v0``, or its ``-ColorShift-v0`` twin when the run is perturbed."""
        return f"kdpe_gym/{task}{'-ColorShift-v0' if settings.perturbed else '-v0'}"

    def env_kwargs(self, env_ids: list[str], settings: RunSettings) -> dict[str, Any]:
        """The observation mode for this package's tasks; foreign ids keep their own actions."""
        if all(e.startswith("kdpe_gym/") for e in env_ids):
            return {"obs_mode": self.options(settings).obs_mode}
        return {"action_mode": None}

    def max_steps(self, quality: str, env_id: str, settings: RunSettings) -> int | None:
        """``--max-steps``, else the task's thesis ``mh`` horizon for ``mh`` columns when
        ``--mh-horizon`` is set, else the registered horizon."""
        options = self.options(settings)
        if options.max_steps is not None:
            return options.max_steps
        if options.mh_horizon and quality.split("#")[0] == "mh":
            try:
                row = env_spec(env_id)
            except InputError:
                return None
            if isinstance(row, TaskSpec):
                return row.eval_horizon("mh")
        return None

    def column_label(self, record: dict[str, Any]) -> str:
        """Table 8.1's column: task, data quality and the colour-shift variant."""
        from kdpe_gym.manipulation.report import column_label

        return column_label(record)

    def settings_lines(self, settings: RunSettings) -> list[str]:
        """The population, sampler, observation mode and variant of the run."""
        options = self.options(settings)
        variant = "colorshift" if options.perturbed else "standard"
        return [
            f"- population N: {options.population}; sampler: {options.sampler}; "
            f"observations: {options.obs_mode}; variant: {variant}"
        ]


FAMILY = FamilySpec(
    MANIPULATION,
    "kdpe_gym.manipulation.report",
    ("dp", "kdpe", "tr-kdpe", "kdpe-ood"),
    (("action_mode", "abs_rot6d"),),
    methods=(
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
    ),
    hooks=f"{__name__}:ManipulationHooks",
)
"""The family's declaration (found through ``registry.FAMILY_DECLARATIONS``)."""
