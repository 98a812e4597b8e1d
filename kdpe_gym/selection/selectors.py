"""Test-time selectors: choose one trajectory from a population sampled for one observation.

A population is (N, T, D) — N trajectories of T actions — or a batch (B, N, T, D), as a numpy
array or a torch tensor on any device. Selectors see only the actions they are given: the
policy wrapper passes the *executed* slice of each sampled trajectory, so "the last action" is
the last action the robot will execute (thesis ch. 8).

- :class:`UniformSelector` — Diffusion Policy's baseline: a uniformly random member (seeded).
- :class:`KDPESelector` — the highest KDE density of the last action (thesis eq. 8.6).
- :class:`KDPEOODSelector` — the lowest density of the same scores (the outlier ablation).
- :class:`TrKDPESelector` — the highest Markov trajectory log-density (eq. 8.7–8.10).
- :class:`DirectionKDPESelector` — beyond the thesis: KDPE with every member's motion rescaled
  to the population's median length, so the density no longer favours members that barely
  move.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import torch

from kdpe_gym.selection.kernel import (
    ArrayLike,
    Bandwidths,
    _slice_rows,
    as_float64_tensor,
    log_density_tensor,
    pairwise_exponent,
    row_chunks,
)
from kdpe_gym.selection.layout import ActionLayout

Generator = np.random.Generator | torch.Generator | int | None


@dataclass(frozen=True)
class Selection:
    """What a selector chose and why.

    Attributes:
        index: the chosen member: an ``int`` for an (N, T, D) population, an int64 array (numpy
            input) or tensor (torch input, on its device) of shape (B,) for a batch.
        scores: one score per member, (N,) or (B, N), float64, in the population's kind:
            densities ρ for KDPE/KDPE-OOD, trajectory log-densities for Tr-KDPE, the draw
            probability 1/N for the uniform baseline.
        method: the selector's name (``"dp"``, ``"kdpe"``, ``"kdpe-ood"``, ``"tr-kdpe"``).
    """

    index: int | np.ndarray | torch.Tensor
    scores: np.ndarray | torch.Tensor
    method: str

    def take(self, population: ArrayLike) -> ArrayLike:
        """The chosen trajectories: (T, D) for one population, (B, T, D) for a batch."""
        if isinstance(self.index, int):
            return population[self.index]
        if isinstance(population, torch.Tensor):
            idx = torch.as_tensor(self.index, device=population.device)
            return population[torch.arange(population.shape[0], device=population.device), idx]
        idx = np.asarray(self.index)
        return population[np.arange(population.shape[0]), idx]


def _as_population(population: ArrayLike, layout: ActionLayout | None, min_size: int):
    """Validate a population and view it as a float64 (B, N, T, D) tensor.

    ``layout=None`` accepts any action dimension (the uniform baseline needs no kernel).
    """
    t, back = as_float64_tensor(population, "population")
    if t.ndim not in (3, 4):
        raise ValueError(
            f"population must have shape (N, T, D) or (B, N, T, D), got {tuple(t.shape)}"
        )
    if layout is not None:
        layout.check_dim(t.shape[-1])
    batched = t.ndim == 4
    t = t if batched else t.unsqueeze(0)
    n, steps = t.shape[1], t.shape[2]
    if n < min_size:
        raise ValueError(
            f"a kernel density estimate needs a population of at least {min_size} trajectories, "
            f"got N={n}; sample more trajectories per observation"
        )
    if steps < 1:
        raise ValueError("population trajectories must hold at least one action (T >= 1)")
    return t, back, batched


def _finish(
    index: torch.Tensor, scores: torch.Tensor, back, batched: bool, method: str
) -> Selection:
    if batched:
        return Selection(index=back(index), scores=back(scores), method=method)
    return Selection(index=int(index[0]), scores=back(scores[0]), method=method)


class Selector(ABC):
    """Chooses one trajectory per population. Subclasses set ``name`` and implement ``select``."""

    name: str = ""

    @abstractmethod
    def select(self, population: ArrayLike, generator: Generator = None) -> Selection:
        """Choose among (N, T, D) or (B, N, T, D) trajectories; see :class:`Selection`."""


class UniformSelector(Selector):
    """Diffusion Policy's behaviour: execute a uniformly random member of the population.

    Drawing from the same population as KDPE (rather than sampling a single trajectory) keeps
    the comparison on identical noise, as in the thesis' protocol.

    Args:
        seed: seeds the selector's own generator, used when ``select`` gets none.
    """

    name = "dp"

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def select(self, population: ArrayLike, generator: Generator = None) -> Selection:
        """Draw one member per population with ``generator`` (a numpy Generator, an int seed,
        a torch Generator) or, if ``None``, the selector's own generator."""
        t, back, batched = _as_population(population, None, 1)
        b, n = t.shape[0], t.shape[1]
        if isinstance(generator, torch.Generator):
            index = torch.randint(n, (b,), generator=generator, device=generator.device).to(
                t.device
            )
        else:
            rng = np.random.default_rng(generator) if isinstance(generator, int) else generator
            rng = rng if rng is not None else self._rng
            index = torch.from_numpy(rng.integers(0, n, size=b)).to(t.device)
        scores = torch.full((b, n), 1.0 / n, dtype=torch.float64, device=t.device)
        return _finish(index, scores, back, batched, self.name)


class _KernelSelector(Selector, ABC):
    """Shared construction of the kernel-based selectors."""

    def __init__(
        self, layout: ActionLayout | None = None, bandwidths: Bandwidths | None = None
    ) -> None:
        self.layout = layout or ActionLayout()
        self.bandwidths = bandwidths or Bandwidths()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(layout={self.layout!r}, bandwidths={self.bandwidths!r})"


class KDPESelector(_KernelSelector):
    """KDPE: the trajectory whose last action has the highest KDE density (thesis eq. 8.6)."""

    name = "kdpe"
    _pick_max = True

    def select(self, population: ArrayLike, generator: Generator = None) -> Selection:
        """Score every member by ρ of its last action; ``generator`` is unused (deterministic)."""
        t, back, batched = _as_population(population, self.layout, 2)
        log_rho = log_density_tensor(t[:, :, -1, :], self.layout, self.bandwidths)
        index = log_rho.argmax(-1) if self._pick_max else log_rho.argmin(-1)
        return _finish(index, torch.exp(log_rho), back, batched, self.name)


class KDPEOODSelector(KDPESelector):
    """KDPE-OOD: the least represented last action (argmin density) — the thesis' ablation
    showing that executing outliers hurts."""

    name = "kdpe-ood"
    _pick_max = False


class TrKDPESelector(_KernelSelector):
    """Tr-KDPE: the highest trajectory log-density under a first-order Markov factorisation,

        log p(a_1..a_T) = log ρ(a_1) + Σ_{t≥2} [log ĝ(a_{t−1}, a_t) − log ĥ(a_{t−1})],

    with ĝ(x, y) = 1/N Σ_j k(x, x_j) k(y, y_j) and ĥ(x) = 1/N Σ_j k(x, x_j) (eq. 8.7–8.10).
    """

    name = "tr-kdpe"

    def select(self, population: ArrayLike, generator: Generator = None) -> Selection:
        """Score every member by its trajectory log-density; ``generator`` is unused."""
        t, back, batched = _as_population(population, self.layout, 2)
        scores = trajectory_log_density(t, self.layout, self.bandwidths)
        return _finish(scores.argmax(-1), scores, back, batched, self.name)


class DirectionKDPESelector(_KernelSelector):
    """KDPE over the direction of each member's motion, not over how far it goes.

    On mixed-quality data the last actions of slow or pausing members pile up near the current
    pose, and the last actions of members heading in slightly different directions average
    towards it too, so the highest density sits on members that move less than typical
    (KDPE's picks were measured at mean normalised displacement rank ≈ 0.26 on Lift mh,
    against 0.5 for a uniform pick). This selector removes the length of the motion from the
    density: for member i with executed positions p_{i,1..T},

        Δ_i = p_{i,T} − p_{i,1},   m̄ = median_j ‖Δ_j‖,   q_i = m̄ · Δ_i / ‖Δ_i‖

    (q_i = 0 when Δ_i = 0), and it scores ρ over (q_i, R_{i,T}, g_{i,T}) with KDPE's kernel and
    bandwidths: every member is placed at the same distance from its start, so members are
    compared on where they head, how they turn and what the gripper does. Several arms are
    treated arm by arm. With T = 1 every Δ_i is 0 and the selector scores rotations and
    gripper only. The argmax is taken as in :class:`KDPESelector`.
    """

    name = "kdpe-dir"

    def select(self, population: ArrayLike, generator: Generator = None) -> Selection:
        """Score every member by ρ of its length-normalised motion; ``generator`` is unused."""
        t, back, batched = _as_population(population, self.layout, 2)
        support = direction_support(t, self.layout)
        log_rho = log_density_tensor(support, self.layout, self.bandwidths)
        return _finish(log_rho.argmax(-1), torch.exp(log_rho), back, batched, self.name)


def direction_support(population: torch.Tensor, layout: ActionLayout) -> torch.Tensor:
    """The last actions of a validated (B, N, T, D) population with each arm's position
    replaced by its motion direction scaled to the population's median motion length, q_i of
    :class:`DirectionKDPESelector` → (B, N, D)."""
    support = population[:, :, -1, :].clone()
    for arm in layout.arms:
        pos = slice(arm.position, arm.position + 3)
        motion = population[:, :, -1, pos] - population[:, :, 0, pos]  # (B, N, 3)
        length = torch.linalg.vector_norm(motion, dim=-1, keepdim=True)
        typical = torch.quantile(length, 0.5, dim=1, keepdim=True)  # (B, 1, 1), as np.median
        unit = torch.where(length > 0, motion / length.clamp_min(1e-300), torch.zeros_like(motion))
        support[:, :, pos] = typical * unit
    return support


def trajectory_log_density(
    population: torch.Tensor, layout: ActionLayout, bandwidths: Bandwidths
) -> torch.Tensor:
    """Tr-KDPE's log p(a_1..a_T) for a validated float64 (B, N, T, D) population → (B, N)."""
    n, steps = population.shape[1], population.shape[2]
    poses = layout.split(population.transpose(1, 2))  # (B, T, N, ·)
    log_norm = bandwidths.log_normalizer(layout)
    parts = []
    for rows in row_chunks(n, n, per_pair_factor=2 * steps):
        # log k(a_{t,i}, a_{t,j}) for every step t: (B, T, rows, N)
        log_k = pairwise_exponent(_slice_rows(poses, rows), poses, bandwidths) + log_norm
        score = torch.logsumexp(log_k[:, 0], dim=-1) - math.log(n)
        if steps > 1:
            joint = torch.logsumexp(log_k[:, :-1] + log_k[:, 1:], dim=-1)
            marginal = torch.logsumexp(log_k[:, :-1], dim=-1)
            score = score + (joint - marginal).sum(dim=1)
        parts.append(score)
    return torch.cat(parts, dim=-1)


SELECTORS: dict[str, type[Selector]] = {
    "dp": UniformSelector,
    "kdpe": KDPESelector,
    "kdpe-ood": KDPEOODSelector,
    "tr-kdpe": TrKDPESelector,
    "kdpe-dir": DirectionKDPESelector,
}


def make_selector(
    name: str,
    layout: ActionLayout | None = None,
    bandwidths: Bandwidths | None = None,
    seed: int | None = None,
) -> Selector:
    """A selector by method name: ``"dp"``, ``"kdpe"``, ``"kdpe-ood"``, ``"tr-kdpe"`` or
    ``"kdpe-dir"``."""
    key = name.lower().replace("_", "-")
    if key not in SELECTORS:
        raise ValueError(f"unknown selection method {name!r}; choose one of {sorted(SELECTORS)}")
    if key == "dp":
        return UniformSelector(seed=seed)
    return SELECTORS[key](layout=layout, bandwidths=bandwidths)
