"""How far the chosen trajectory moves the hand, compared with the rest of its population.

On mixed-quality data a density over the *last executed action* can favour the members that
barely move: slow and pausing operators end their chunk near the current pose, so those end
points pile up and their density is high. This module measures that bias for any
selector, one decision at a time:

- the displacement of member i is ‖p_i − p_eef‖, the distance between the position of its last
  executed action and the current end-effector position (for several arms, the Euclidean norm
  over all arms' position differences);
- the chosen member's **displacement rank** among the N members, 0 = moves least. Members
  at exactly equal distances share the mean of the ranks they span (fractional ranking,
  ``scipy.stats.rankdata(method="average")`` minus 1), so the rank never depends on member
  order and a population whose displacements are all equal gives every member the middle
  rank (N − 1) / 2;
- the **normalised rank** rank / (N − 1) in [0, 1]; a selector that ignores displacement
  averages 0.5 over many decisions, KDPE on Lift mh about 0.26 (measured on a 3000-step
  checkpoint). It is NaN for N = 1, where there is nothing to rank;
- the population's displacement **spread**: median, inter-quartile range (75th − 25th
  percentile, linear interpolation) and the chosen member's displacement over that median.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.stats import rankdata

from kdpe_gym.selection.kernel import ArrayLike, as_float64_tensor
from kdpe_gym.selection.layout import ActionLayout


@dataclass(frozen=True)
class DisplacementDiagnostic:
    """The displacement diagnostic of B decisions (float64 numpy arrays).

    Shapes are (B,) for a batch of populations and () for a single (N, T, D) population;
    ``displacements`` adds the member axis: (B, N) or (N,).

    Attributes:
        displacements: every member's displacement, metres.
        rank: the chosen member's fractional rank in [0, N − 1], 0 = moves least.
        normalized_rank: ``rank / (N − 1)`` in [0, 1]; NaN when N = 1.
        chosen: the chosen member's displacement, metres.
        median: the population's median displacement, metres.
        iqr: its inter-quartile range, metres.
        ratio: ``chosen / median``; NaN when the median is 0.
    """

    displacements: np.ndarray
    rank: np.ndarray
    normalized_rank: np.ndarray
    chosen: np.ndarray
    median: np.ndarray
    iqr: np.ndarray
    ratio: np.ndarray


def population_tensor(population: ArrayLike, layout: ActionLayout) -> torch.Tensor:
    """``population`` as a float64 tensor, validated: (N, T, D) or (B, N, T, D), T ≥ 1, D the
    layout's dimension."""
    pop, _ = as_float64_tensor(population, "population")
    if pop.ndim not in (3, 4):
        raise ValueError(
            f"population must have shape (N, T, D) or (B, N, T, D), got {tuple(pop.shape)}"
        )
    layout.check_dim(pop.shape[-1])
    if pop.shape[-2] < 1:
        raise ValueError("population trajectories must hold at least one action (T >= 1)")
    return pop


def member_displacements(
    population: ArrayLike, eef_position: ArrayLike, layout: ActionLayout | None = None
) -> np.ndarray:
    """‖position of each member's last action − current end-effector position‖.

    Args:
        population: executed slices (N, T, D) or (B, N, T, D) in ``layout``.
        eef_position: the current end-effector position, (3,) / (B, 3) for one arm,
            (A, 3) / (B, A, 3) for a layout of A arms.
        layout: the action layout (default: the 10-D pos | rot6d | gripper).

    Returns:
        (N,) or (B, N) float64 distances in metres.
    """
    layout = layout or ActionLayout()
    pop = population_tensor(population, layout)
    batched = pop.ndim == 4
    pop = pop if batched else pop.unsqueeze(0)
    eef, _ = as_float64_tensor(eef_position, "eef_position")
    eef = eef.to(pop.device)
    arms = len(layout.arms)
    expected = (pop.shape[0], arms, 3)
    eef = eef.reshape(1, *eef.shape) if not batched else eef
    if arms == 1 and eef.ndim == 2:
        eef = eef.unsqueeze(1)
    if tuple(eef.shape) != expected:
        per_decision = "3" if arms == 1 else f"{arms}, 3"
        want = f"({pop.shape[0]}, {per_decision})" if batched else f"({per_decision},)"
        raise ValueError(
            f"eef_position must have shape {want} for this population ({arms} arm(s)), "
            f"got {tuple(np.shape(eef_position))}"
        )
    last = pop[:, :, -1, :]  # (B, N, D)
    squared = torch.zeros(last.shape[:2], dtype=torch.float64, device=pop.device)
    for k, arm in enumerate(layout.arms):
        delta = last[..., arm.position : arm.position + 3] - eef[:, k].unsqueeze(1)
        squared = squared + (delta * delta).sum(-1)
    out = squared.sqrt().cpu().numpy()
    return out if batched else out[0]


def chosen_indices(
    chosen: int | np.ndarray | torch.Tensor, b: int, n: int, batched: bool
) -> np.ndarray:
    """``chosen`` as (B,) integer indices into populations of N members, validated: one
    index per population (a plain int for an unbatched population), each in [0, N − 1]."""
    index = np.asarray(
        chosen.detach().cpu().numpy() if isinstance(chosen, torch.Tensor) else chosen
    )
    if not np.issubdtype(index.dtype, np.integer):
        raise ValueError(f"chosen must hold integer indices, got dtype {index.dtype}")
    index = index.reshape(-1) if batched else index.reshape(1)
    if index.shape != (b,):
        raise ValueError(
            f"chosen must hold one index per population ({b}), got shape {np.shape(chosen)}"
        )
    if (index < 0).any() or (index >= n).any():
        raise ValueError(f"chosen indices must lie in [0, {n - 1}], got {index.tolist()}")
    return index


def displacement_diagnostic(
    population: ArrayLike,
    eef_position: ArrayLike,
    chosen: int | np.ndarray | torch.Tensor,
    layout: ActionLayout | None = None,
) -> DisplacementDiagnostic:
    """The chosen members' displacement rank and their populations' displacement spread.

    Args:
        population: executed slices (N, T, D) or (B, N, T, D), numpy or torch.
        eef_position: current end-effector position(s), see :func:`member_displacements`.
        chosen: the chosen member: an int for one population, (B,) indices for a batch
            (e.g. ``Selection.index``).
        layout: the action layout (default: the 10-D pos | rot6d | gripper).
    """
    disp = member_displacements(population, eef_position, layout)
    batched = disp.ndim == 2
    disp2 = disp if batched else disp[None]
    b, n = disp2.shape
    index = chosen_indices(chosen, b, n, batched)
    ranks = rankdata(disp2, method="average", axis=-1) - 1.0
    rows = np.arange(b)
    rank = ranks[rows, index]
    normalized = rank / (n - 1) if n > 1 else np.full(b, np.nan)
    picked = disp2[rows, index]
    q25, median, q75 = np.percentile(disp2, [25.0, 50.0, 75.0], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(median > 0, picked / np.where(median > 0, median, 1.0), np.nan)

    def shape(x: np.ndarray) -> np.ndarray:
        return x if batched else x[0]

    return DisplacementDiagnostic(
        displacements=disp,
        rank=shape(rank),
        normalized_rank=shape(normalized),
        chosen=shape(picked),
        median=shape(median),
        iqr=shape(q75 - q25),
        ratio=shape(ratio),
    )
