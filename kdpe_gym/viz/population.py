"""One decision's population as something to draw: poses along every trajectory, and its scores.

A :class:`~kdpe_gym.manipulation.wrappers.policies.DecisionRecord` keeps only what the selector
scored (the
last executed action of each member) and the executed actions of the chosen one. Drawing the
population needs all N trajectories over the full horizon, so a :class:`PopulationView` holds
them (the rollout replay captures them from the sampler, see :mod:`kdpe_gym.viz.rollout`), and
:func:`score_population` re-scores them with the selectors of :mod:`kdpe_gym.selection` under any
bandwidths — the analysis the thesis used to choose its kernel bandwidths (§8.11).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from kdpe_gym.errors import InputError
from kdpe_gym.selection import ActionLayout, Bandwidths, TrKDPESelector, log_density

SCORE_NAMES: tuple[str, ...] = ("kdpe", "tr-kdpe", "none")
"""What a population can be coloured by: KDPE's log density of the last executed action,
Tr-KDPE's trajectory log density, or nothing."""

SCORE_LABELS: dict[str, str] = {
    "kdpe": "log ρ(last executed action) (KDPE)",
    "tr-kdpe": "log p(executed trajectory) (Tr-KDPE)",
}


@dataclass(frozen=True)
class PopulationView:
    """All N trajectories of one decision and which one was executed.

    Attributes:
        actions: (N, H, D) unnormalized actions over the full prediction horizon.
        executed: the horizon indices that are executed (the slice selectors score).
        index: the executed member.
        method: the selector that chose it.
        decision: the decision's number within the episode.
        env_step: the env step at which it was taken.
        episode_seed: the episode (env) seed its noise came from.
        layout: where positions, rotations and grippers sit in an action.
    """

    actions: np.ndarray
    executed: slice
    index: int
    method: str
    decision: int = 0
    env_step: int = 0
    episode_seed: int = 0
    layout: ActionLayout = field(default_factory=ActionLayout)

    def __post_init__(self) -> None:
        actions = np.asarray(self.actions)
        if actions.ndim != 3:
            raise InputError(f"a population must have shape (N, H, D), got {actions.shape}")
        self.layout.check_dim(actions.shape[-1])
        if not 0 <= self.index < actions.shape[0]:
            raise InputError(f"chosen index {self.index} is outside a population of {len(self)}")

    def __len__(self) -> int:
        return int(np.asarray(self.actions).shape[0])

    @property
    def executed_actions(self) -> np.ndarray:
        """(N, n_action_steps, D): the part of each trajectory that would run."""
        return np.asarray(self.actions)[:, self.executed]


@dataclass(frozen=True)
class TrajectoryPoses:
    """The poses along trajectories of one arm, as drawn.

    Attributes:
        positions: (N, T, 3) end-effector targets in metres.
        rotations: (N, T, 3, 3) rotation matrices.
        gripper: (N, T) gripper commands (-1 open, +1 closed); zeros for an arm without one.
    """

    positions: np.ndarray
    rotations: np.ndarray
    gripper: np.ndarray


def trajectory_poses(actions: np.ndarray, layout: ActionLayout) -> list[TrajectoryPoses]:
    """Per-arm poses of (N, T, D) actions, through the layout the selectors use."""
    values = torch.as_tensor(np.asarray(actions, dtype=np.float64))
    out = []
    for arm in layout.split(values):
        gripper = (
            torch.zeros(values.shape[:-1], dtype=torch.float64)
            if arm.gripper is None
            else arm.gripper[..., 0]
        )
        out.append(
            TrajectoryPoses(
                positions=arm.position.numpy(),
                rotations=arm.rotation.numpy(),
                gripper=gripper.numpy(),
            )
        )
    return out


def score_population(
    view: PopulationView, score: str, bandwidths: Bandwidths | None = None
) -> np.ndarray | None:
    """(N,) log scores of the population's executed slices; ``None`` for ``score="none"``.

    ``"kdpe"`` is log ρ of each member's last executed action (KDPE's argmax criterion, thesis
    eq. 8.6), ``"tr-kdpe"`` Tr-KDPE's trajectory log density (eq. 8.7–8.10). Logs, because
    densities of one population span many orders of magnitude.
    """
    if score not in SCORE_NAMES:
        raise InputError(f"unknown score {score!r}; choose one of {list(SCORE_NAMES)}")
    if score == "none":
        return None
    if len(view) < 2:
        raise InputError("a kernel density score needs a population of at least 2 trajectories")
    bandwidths = bandwidths or Bandwidths()
    executed = view.executed_actions.astype(np.float64)
    if score == "kdpe":
        return np.asarray(log_density(executed[:, -1], view.layout, bandwidths))
    selection = TrKDPESelector(layout=view.layout, bandwidths=bandwidths).select(executed)
    return np.asarray(selection.scores)


def bandwidth_grid(
    pos: Sequence[float] | None = None,
    rot: Sequence[float] | None = None,
    grip: Sequence[float] | None = None,
) -> list[Bandwidths]:
    """Every combination of the given bandwidth values (unset ones keep the thesis' value)."""
    default = Bandwidths()
    grid = []
    for p in pos or (default.pos,):
        for r in rot or (default.rot,):
            for g in grip or (default.grip,):
                grid.append(Bandwidths(pos=float(p), rot=float(r), grip=float(g)))
    return grid


def bandwidth_label(bandwidths: Bandwidths) -> str:
    """An entity-path-safe name of a bandwidth setting: ``pos0.05_rot0.25_grip1``."""
    return f"pos{bandwidths.pos:g}_rot{bandwidths.rot:g}_grip{bandwidths.grip:g}"


def population_spread(view: PopulationView) -> float:
    """Norm of the per-axis standard deviation of the last executed positions (metres), the
    same spread the benchmark records (``DecisionRecord.summary()["spread_pos"]``)."""
    last = view.executed_actions[:, -1]
    position = trajectory_poses(last[:, None], view.layout)[0].positions[:, 0]
    return float(np.linalg.norm(position.std(axis=0)))
