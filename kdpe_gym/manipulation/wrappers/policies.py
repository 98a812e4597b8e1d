"""Sampler + selector = a policy: DP, KDPE, Tr-KDPE and KDPE-OOD for gym, SB3 and LeRobot loops.

At each decision a :class:`~kdpe_gym.manipulation.wrappers.sampler.PopulationSampler` draws N
trajectories
for the current observation history, a selector from :mod:`kdpe_gym.selection` scores their
*executed* slice and chooses one, and its first ``n_action_steps`` actions are executed before
the next decision (receding horizon).

Noise for decision ``k`` of an episode with seed ``s`` comes from
``decision_generator(s, k)``, so every method sees the same populations on the same scene; the
DP baseline draws uniformly from that same population (thesis ch. 8).

Three ways in:

- ``act(observation)`` in a ``gym.make`` loop (call ``reset(seed)`` with the env's seed), or with
  a batched observation from a vector env (``episode_start`` marks envs that were reset);
- ``predict(observation, state, episode_start, deterministic)`` for stable-baselines3's
  ``evaluate_policy``;
- ``act_lerobot(batch)`` on LeRobot-format observations (used by the ``kdpe`` LeRobot policy).

Every decision appends a :class:`DecisionRecord` (what was chosen and why) to ``records``.
"""

from __future__ import annotations

import hashlib
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from kdpe_gym.contracts.features import OBS_STATE
from kdpe_gym.manipulation.wrappers.observations import ObservationAdapter, check_compatibility
from kdpe_gym.manipulation.wrappers.sampler import (
    DiffusionPopulationSampler,
    PopulationSampler,
    decision_generator,
)
from kdpe_gym.selection import ActionLayout, Bandwidths, Selector, UniformSelector, make_selector
from kdpe_gym.selection.diagnostics import displacement_diagnostic


@dataclass(frozen=True)
class DecisionRecord:
    """One decision: what was chosen and why.

    Attributes:
        env_index: row of the (vector) env.
        episode_seed: the seed the decision's noise was drawn from.
        decision: index of the decision within the episode (0, 1, ...).
        env_step: env step at which the decision was taken.
        method: selector name (``"dp"``, ``"kdpe"``, ``"tr-kdpe"``, ``"kdpe-ood"``).
        index: the chosen member of the population.
        scores: (N,) the selector's score of every member.
        last_actions: (N, D) last executed action of every member (the KDE's support).
        chosen: (n_action_steps, D) the executed actions.
        displacement_rank: the chosen member's rank among the N by displacement (‖its last
            executed position − the current end-effector position‖), 0 = moves least, ties
            averaged (:func:`kdpe_gym.selection.diagnostics.displacement_diagnostic`);
            ``None`` when the checkpoint has no ``observation.state`` to read the position from.
        displacement_rank_normalized: that rank / (N − 1) in [0, 1] (``None`` for N = 1).
        displacement_chosen: the chosen member's displacement, metres.
        displacement_median, displacement_iqr: the population's displacement median and
            inter-quartile range, metres.
        observation_digest: 16 hex digits hashing the bytes of the observation history the
            model was given; two runs whose digests agree saw bit-identical inputs.
        population_digest: the same for the sampled population's executed slices, the scores
            and the choice; where observation digests agree and these do not, the model or the
            selector computed differently.
    """

    env_index: int
    episode_seed: int
    decision: int
    env_step: int
    method: str
    index: int
    scores: np.ndarray
    last_actions: np.ndarray
    chosen: np.ndarray
    displacement_rank: float | None = None
    displacement_rank_normalized: float | None = None
    displacement_chosen: float | None = None
    displacement_median: float | None = None
    displacement_iqr: float | None = None
    observation_digest: str | None = None
    population_digest: str | None = None

    def summary(self) -> dict[str, float | int | str | None]:
        """Scalars for logs and result stores: choice, score range, population spread and the
        displacement diagnostic (``None`` where it is unknown)."""
        spread = self.last_actions.std(axis=0)
        return {
            "env_index": self.env_index,
            "episode_seed": self.episode_seed,
            "decision": self.decision,
            "env_step": self.env_step,
            "method": self.method,
            "index": self.index,
            "score_chosen": float(self.scores[self.index]),
            "score_min": float(self.scores.min()),
            "score_max": float(self.scores.max()),
            "population": int(self.scores.shape[0]),
            "spread_pos": float(np.linalg.norm(spread[:3])),
            "displacement_rank": self.displacement_rank,
            "displacement_rank_normalized": self.displacement_rank_normalized,
            "displacement_chosen": self.displacement_chosen,
            "displacement_median": self.displacement_median,
            "displacement_iqr": self.displacement_iqr,
        }


def bytes_digest(*arrays: np.ndarray | torch.Tensor) -> str:
    """16 hex digits of the arrays' dtypes, shapes and bytes (bit-level identity, not value)."""
    digest = hashlib.blake2b(digest_size=8)
    for array in arrays:
        value = array.detach().cpu().numpy() if isinstance(array, torch.Tensor) else array
        value = np.ascontiguousarray(value)
        digest.update(f"{value.dtype.str}{value.shape}".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def displacement_fields(
    candidates: torch.Tensor, state: torch.Tensor | None, index: int, layout: ActionLayout
) -> dict[str, float | None]:
    """The displacement diagnostic of one decision as :class:`DecisionRecord` fields.

    ``state`` is the current ``observation.state`` (eef position first, as the adapter builds
    it); without it, or for a multi-arm layout, every field is ``None``.
    """
    if state is None or len(layout.arms) != 1:
        return {}
    diag = displacement_diagnostic(candidates, state[:3], index, layout)
    normalized = float(diag.normalized_rank)
    return {
        "displacement_rank": float(diag.rank),
        "displacement_rank_normalized": None if np.isnan(normalized) else normalized,
        "displacement_chosen": float(diag.chosen),
        "displacement_median": float(diag.median),
        "displacement_iqr": float(diag.iqr),
    }


def selection_rng(episode_seed: int, decision: int, selection_seed: int = 0) -> np.random.Generator:
    """The baseline's draw for one decision, independent of the diffusion noise stream.

    ``selection_seed`` tells repeats of a stochastic selector apart: the same scene and the
    same populations, a different uniform draw.
    """
    entropy = [int(episode_seed), int(decision), 1, int(selection_seed)]
    return np.random.default_rng(np.random.SeedSequence(entropy))


class _EnvSlot:
    """Per-env state of the receding-horizon loop."""

    def __init__(self, seed: int, n_obs_steps: int, n_action_steps: int) -> None:
        self.seed = seed
        self.history: deque[dict[str, torch.Tensor]] = deque(maxlen=n_obs_steps)
        self.queue: deque[np.ndarray] = deque(maxlen=n_action_steps)
        self.decision = 0
        self.step = 0


class SelectionPolicy:
    """A population sampler joined with a selector, executed with a receding horizon.

    Args:
        sampler: draws (B, N, H, D) populations (e.g. :class:`DiffusionPopulationSampler`).
        selector: chooses among the executed slices (any :class:`kdpe_gym.selection.Selector`).
        population_size: N, trajectories per decision.
        seed: first episode seed used when ``reset`` is called without one (SB3 / LeRobot loops
            number episodes seed, seed + 1, ...).
        layout: the action layout the checkpoint's actions follow (checked against it).
        record: keep a :class:`DecisionRecord` per decision in ``records``.
        selection_seed: seeds stochastic selectors' draws together with (episode seed,
            decision); repeats of the DP baseline use different values.
    """

    method: ClassVar[str | None] = None

    def __init__(
        self,
        sampler: PopulationSampler,
        selector: Selector,
        population_size: int = 100,
        seed: int = 0,
        layout: ActionLayout | None = None,
        record: bool = True,
        selection_seed: int = 0,
    ) -> None:
        if population_size < 1:
            raise ValueError(f"population_size must be at least 1, got {population_size}")
        if not isinstance(selector, UniformSelector) and population_size < 2:
            raise ValueError(
                f"{type(selector).__name__} estimates a density over the population: use "
                f"population_size >= 2 (the thesis uses 100), got {population_size}"
            )
        self.sampler = sampler
        self.selector = selector
        self.population_size = int(population_size)
        self.layout = layout or ActionLayout()
        self.record = record
        self.records: list[DecisionRecord] = []
        self.adapter = ObservationAdapter(sampler.input_features)
        check_compatibility(self.adapter, sampler.action_dim, self.layout.dim)
        self._seed = int(seed)
        self._next_seed = int(seed)
        self.selection_seed = int(selection_seed)
        self._slots: list[_EnvSlot] | None = None
        self._checked_observation = False

    # ---- construction -------------------------------------------------------------------
    @classmethod
    def from_pretrained(
        cls,
        checkpoint: str | Path,
        population_size: int = 100,
        *,
        method: str | None = None,
        bandwidths: Bandwidths | None = None,
        layout: ActionLayout | None = None,
        noise_scheduler: str | None = "DDIM",
        num_inference_steps: int | None = 10,
        device: str | torch.device | None = None,
        seed: int = 0,
        env=None,
        record: bool = True,
        selection_seed: int = 0,
    ) -> SelectionPolicy:
        """Load a LeRobot diffusion checkpoint and wrap it with this class's selector.

        ``method`` is needed only on :class:`SelectionPolicy` itself (``"dp"``, ``"kdpe"``,
        ``"tr-kdpe"``, ``"kdpe-ood"``); the subclasses fix it. ``noise_scheduler`` /
        ``num_inference_steps`` choose the denoising at evaluation time (``None`` keeps the
        checkpoint's). With ``env``, the layouts are checked against it immediately.
        """
        name = cls.method or method
        if name is None:
            raise ValueError(
                "SelectionPolicy.from_pretrained needs method='dp'|'kdpe'|'tr-kdpe'|'kdpe-ood' "
                "(or use DPPolicy / KDPEPolicy / TrKDPEPolicy / KDPEOODPolicy)"
            )
        if cls.method is not None and method is not None and method != cls.method:
            raise ValueError(f"{cls.__name__} always uses method {cls.method!r}, got {method!r}")
        sampler = DiffusionPopulationSampler.from_pretrained(
            checkpoint, noise_scheduler, num_inference_steps, device
        )
        policy = cls.from_sampler(
            sampler,
            population_size,
            method=name,
            bandwidths=bandwidths,
            layout=layout,
            seed=seed,
            record=record,
            selection_seed=selection_seed,
        )
        if env is not None:
            policy.check_env(env)
        return policy

    @classmethod
    def from_sampler(
        cls,
        sampler: PopulationSampler,
        population_size: int = 100,
        *,
        method: str | None = None,
        bandwidths: Bandwidths | None = None,
        layout: ActionLayout | None = None,
        seed: int = 0,
        record: bool = True,
        selection_seed: int = 0,
    ) -> SelectionPolicy:
        """Join an already loaded sampler with this class's selector (``method`` on
        :class:`SelectionPolicy` itself), so several policies can share one model."""
        name = cls.method or method
        if name is None:
            raise ValueError("SelectionPolicy.from_sampler needs method='dp'|'kdpe'|...")
        layout = layout or ActionLayout()
        selector = make_selector(name, layout=layout, bandwidths=bandwidths, seed=seed)
        return cls(
            sampler,
            selector,
            population_size,
            seed=seed,
            layout=layout,
            record=record,
            selection_seed=selection_seed,
        )

    def episode_stats(self) -> dict[str, float | int | list[int] | None]:
        """Per-episode summary of the decisions (benchmark records): how many, which member
        was chosen each time, and the means of the per-decision scalars (``None`` when the
        episode took no decision)."""
        summaries = [r.summary() for r in self.records]
        out: dict[str, float | int | list[int] | None] = {
            "decisions": len(self.records),
            "choices": [int(r.index) for r in self.records],
            "observation_digests": [r.observation_digest for r in self.records],
            "population_digests": [r.population_digest for r in self.records],
        }

        def mean(values: list) -> float | None:
            values = [v for v in values if v is not None]
            return float(np.mean(values)) if values else None

        out["score_chosen_mean"] = mean([s["score_chosen"] for s in summaries])
        out["score_gap_mean"] = mean([s["score_max"] - s["score_min"] for s in summaries])
        out["population_spread_mean"] = mean([s["spread_pos"] for s in summaries])
        for key in (k for k in (summaries[0] if summaries else {}) if k.startswith("displacement")):
            out[f"{key}_mean"] = mean([s[key] for s in summaries])
        return out

    def check_env(self, env) -> None:
        """Compare the checkpoint's observation keys and action layout with ``env``'s spaces
        (a gym env or vector env); raises :class:`LayoutMismatchError` naming both."""
        obs_space = getattr(env, "single_observation_space", None) or env.observation_space
        act_space = getattr(env, "single_action_space", None) or env.action_space
        check_compatibility(
            self.adapter, self.sampler.action_dim, self.layout.dim, obs_space, act_space
        )

    # ---- episode bookkeeping ------------------------------------------------------------
    def reset(
        self,
        seed: int | Sequence[int] | None = None,
        num_envs: int | None = None,
        info: Mapping | None = None,
    ) -> None:
        """Start new episodes: forget histories and queued actions, clear ``records``.

        ``seed`` is the env's episode seed (a sequence: one per vector-env row); without it the
        policy numbers episodes from its own ``seed`` again (seed, seed + 1, ... in the order
        episodes start), so every method replays the same noise. ``num_envs`` defaults to the
        length of ``seed`` or, if unknown, is taken from the first observation. ``info`` (the
        env's reset info, :class:`~kdpe_gym.contracts.agent.Agent`'s signature) is not needed.
        """
        self.records = []
        if seed is None:
            self._next_seed = self._seed
            self._slots = None if num_envs is None else [self._new_slot() for _ in range(num_envs)]
            return
        seeds = [int(seed)] if isinstance(seed, int | np.integer) else [int(s) for s in seed]
        if num_envs is not None and num_envs != len(seeds):
            raise ValueError(f"got {len(seeds)} seeds for {num_envs} envs; pass one per env")
        self._slots = [self._new_slot(s) for s in seeds]
        self._next_seed = max(seeds) + 1

    def _new_slot(self, seed: int | None = None) -> _EnvSlot:
        if seed is None:
            seed = self._next_seed
            self._next_seed += 1
        return _EnvSlot(seed, self.sampler.n_obs_steps, self.sampler.n_action_steps)

    def _ensure_slots(self, batch: int, episode_start: np.ndarray | None) -> list[_EnvSlot]:
        if self._slots is None:
            self._slots = [self._new_slot() for _ in range(batch)]
        elif len(self._slots) != batch:
            raise ValueError(
                f"the policy was reset for {len(self._slots)} envs but got {batch} observations;"
                " call reset(seed, num_envs) to match the env"
            )
        if episode_start is not None:
            for b, start in enumerate(np.asarray(episode_start, dtype=bool).reshape(-1)):
                if start and self._slots[b].step > 0:
                    self._slots[b] = self._new_slot()
        return self._slots

    # ---- acting ---------------------------------------------------------------------------
    def act(self, observation: Mapping[str, np.ndarray], episode_start=None) -> np.ndarray:
        """The next action for a kdpe-gym observation: (D,) for one env, (B, D) for a batch."""
        batched = self.adapter.is_batched(observation)
        batch = self.adapter.convert(observation)
        actions = self._act(batch, episode_start)
        return actions if batched else actions[0]

    def predict(
        self,
        observation: Mapping[str, np.ndarray],
        state=None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """stable-baselines3's policy interface, so ``evaluate_policy`` can run the policy.

        ``episode_start`` marks envs whose episode just began (their state is reset);
        ``deterministic`` is accepted for compatibility — determinism comes from the seeds.
        """
        del state, deterministic
        batched = self.adapter.is_batched(observation)
        actions = self._act(self.adapter.convert(observation), episode_start)
        return (actions if batched else actions[0]), None

    def act_lerobot(self, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """(B, D) next actions for LeRobot-format observations (unnormalized, (B, ...))."""
        observation = {k: torch.as_tensor(batch[k]).float() for k in self.adapter.input_features}
        return torch.from_numpy(self._act(observation, None))

    def _act(
        self, observation: Mapping[str, torch.Tensor], episode_start: np.ndarray | None
    ) -> np.ndarray:
        first = next(iter(observation.values()))
        slots = self._ensure_slots(first.shape[0], episode_start)
        for b, slot in enumerate(slots):
            step_obs = {k: v[b].detach().cpu() for k, v in observation.items()}
            if not slot.history:
                slot.history.extend([step_obs] * self.sampler.n_obs_steps)
            else:
                slot.history.append(step_obs)
        pending = [b for b, slot in enumerate(slots) if not slot.queue]
        if pending:
            self._decide(pending)
        actions = np.stack([slot.queue.popleft() for slot in slots])
        for slot in slots:
            slot.step += 1
        return actions.astype(np.float32)

    def choose(
        self,
        history: Mapping[str, torch.Tensor],
        seeds: Sequence[int],
        decisions: Sequence[int],
    ) -> tuple[torch.Tensor, list]:
        """The decision step: sample a population for each row of ``history`` (B, n_obs_steps,
        …) with the noise of (seed, decision), and let the selector choose in each.

        Returns the executed slices (B, N, n_action_steps, D) and one selection per row (its
        ``index``, ``scores``, ``take``). Every way of acting (``act``, ``predict``, the LeRobot
        ``kdpe`` policy) goes through this step.
        """
        generators = [decision_generator(s, d) for s, d in zip(seeds, decisions, strict=True)]
        population = self.sampler.sample(history, self.population_size, generators)
        executed = population.executed_actions
        selections = [
            self.selector.select(executed[i], generator=selection_rng(s, d, self.selection_seed))
            for i, (s, d) in enumerate(zip(seeds, decisions, strict=True))
        ]
        return executed, selections

    def _decide(self, rows: list[int]) -> None:
        slots = [self._slots[b] for b in rows]
        keys = list(self.adapter.input_features)
        stacked = {
            k: torch.stack([torch.stack([h[k] for h in s.history]) for s in slots]) for k in keys
        }
        executed, selections = self.choose(
            stacked, [s.seed for s in slots], [s.decision for s in slots]
        )
        for i, (b, slot) in enumerate(zip(rows, slots, strict=True)):
            candidates = executed[i]
            selection = selections[i]
            index = int(selection.index)
            chosen = candidates[index].cpu().numpy()
            slot.queue.extend(list(chosen))
            if self.record:
                scores = np.asarray(torch.as_tensor(selection.scores).cpu())
                self.records.append(
                    DecisionRecord(
                        env_index=b,
                        episode_seed=slot.seed,
                        decision=slot.decision,
                        env_step=slot.step,
                        method=selection.method,
                        index=index,
                        scores=scores,
                        last_actions=candidates[:, -1].cpu().numpy(),
                        chosen=chosen,
                        observation_digest=bytes_digest(*(stacked[k][i] for k in keys)),
                        population_digest=bytes_digest(candidates, scores, np.array(index)),
                        **displacement_fields(
                            candidates, slot.history[-1].get(OBS_STATE), index, self.layout
                        ),
                    )
                )
            slot.decision += 1


class DPPolicy(SelectionPolicy):
    """Diffusion Policy's baseline: a uniformly random member of the population (seeded)."""

    method = "dp"


class KDPEPolicy(SelectionPolicy):
    """KDPE: the member whose last executed action has the highest kernel density."""

    method = "kdpe"


class TrKDPEPolicy(SelectionPolicy):
    """Tr-KDPE: the member with the highest Markov trajectory density over executed actions."""

    method = "tr-kdpe"


class KDPEOODPolicy(SelectionPolicy):
    """KDPE-OOD: the lowest-density member (the ablation showing outliers hurt)."""

    method = "kdpe-ood"


POLICIES: dict[str, type[SelectionPolicy]] = {
    cls.method: cls for cls in (DPPolicy, KDPEPolicy, TrKDPEPolicy, KDPEOODPolicy)
}
"""Wrapper class per method name."""
