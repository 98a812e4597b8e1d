"""Completion grasp agents for ``kdpe_gym/GraspPartialView-v0``: complete, then plan, then grasp.

:class:`CompletionGrasp` completes the observed partial cloud with a :class:`Completer`
(HyperCompletion, Varley or USN), runs the GPD-style planner
(:func:`kdpe_gym.grasping.planner.plan_grasps`) on the completed cloud and answers with the best
candidate's 10-D action. :class:`ConfidenceCompletionGrasp` re-ranks the planner's candidates
by the completion's confidence in their closing region: the thesis' motivation for a
per-point confidence, never evaluated there. Its score is

    planner score + ``confidence_weight`` · (mean confidence of the completed points in the
    closing region − τ) / (1 − τ)

(τ the sampler's threshold, so the bonus spans [0, 1] over the kept confidences); a candidate
whose closing region holds no completed point gets no bonus.

The agents see only the observation (and the table height from the reset ``info``: scene
geometry a robot knows). With the in-process ``env`` (``AgentContext.env``) they read the
ground truth **only** to report the completion's Jaccard, Chamfer and F-score in
:meth:`episode_stats`, after the grasp is chosen. When the planner finds nothing (too few
points, nothing fits), the agent answers with the planner package's
:func:`~kdpe_gym.grasping.agents.empty_grasp` (open, in empty air: the env records a miss), and
says so in ``episode_stats()["no_candidate"]``. The planner's seed is derived from the episode
seed as :class:`~kdpe_gym.grasping.agents.PartialViewGrasp` derives it; the completion's seed
(sampler start points, dropout masks) is the episode seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from kdpe_gym.contracts.agent import AgentContext, SB3Predict
from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.grasping.completion.completers import Completer, Completion, completer_from_checkpoint
from kdpe_gym.grasping.completion.frame import NormalisedFrame
from kdpe_gym.grasping.completion.metrics import completion_metrics

Planner = Callable[..., list]
DEFAULT_TABLE_HEIGHT_KEY = "table_height"
GT_POINTS = 16384
FRAMES = ("estimated", "ground-truth")


def default_planner() -> Planner:
    """The package's GPD-style planner (:func:`kdpe_gym.grasping.planner.plan_grasps`)."""
    from kdpe_gym.grasping.planner import plan_grasps

    return plan_grasps


def observed_points(observation: Mapping[str, Any]) -> np.ndarray:
    """The observation's partial cloud without the all-zero rows of an empty view."""
    points = np.asarray(observation["points"], dtype=np.float32)
    return points[np.any(points != 0, axis=1)]


class CompletionGrasp(SB3Predict):
    """Complete the partial view, plan on the completion, execute the best candidate.

    Args:
        completer: the completion model behind one call.
        planner: ``planner(points, viewpoint=None, table_height=..., seed=...)`` → candidates
            best first (default :func:`default_planner`, which is also given a
            :class:`~kdpe_gym.grasping.planner.PlannerConfig` for the hand the env's reset
            ``info["hand"]`` names, so plans fit the 2F-85 or the Panda hand; a custom planner
            gets no hand and must know its own).
        env: the in-process env, read only to score the completion in ``episode_stats``.
        merge_partial: plan on the completion plus the observed points (default: the
            completion alone, as the thesis).
        frame: ``"estimated"`` (default): the model works in the normalised frame estimated
            from the visible points, as a robot must; ``"ground-truth"``: in the env's frame
            of the complete object (privileged; it measures how much of the completion's error
            is the estimated frame, as the thesis' dataset protocol does). Bench option
            ``--option frame=ground-truth``.
    """

    method = "completion"

    def __init__(
        self,
        completer: Completer,
        planner: Planner | None = None,
        *,
        env: Any = None,
        merge_partial: bool = False,
        frame: str = "estimated",
    ) -> None:
        if frame not in FRAMES:
            raise InputError(f"unknown completion frame {frame!r}; choose one of {FRAMES}")
        if frame == "ground-truth" and env is None:
            raise InputError("frame='ground-truth' needs the in-process env (AgentContext.env)")
        self.completer = completer
        self.planner = planner or default_planner()
        self.env = env
        self.merge_partial = merge_partial
        self.frame = frame
        self._seed = 0
        self._table_height: float | None = None
        self._stats: dict[str, Any] = {}
        self._planner_seed = 0
        self._planner_options: dict[str, Any] = {}
        self._hand: Any = None
        self.last_completion: Completion | None = None

    def reset(self, seed: int | None = None, info: Mapping[str, Any] | None = None) -> None:
        """Start an episode: the completion's and the planner's seed is the episode's."""
        self._seed = int(seed or 0)
        info = dict(info or {})
        self._planner_seed = int(np.random.SeedSequence([self._seed, 0, 14]).generate_state(1)[0])
        self._table_height = (
            float(info[DEFAULT_TABLE_HEIGHT_KEY]) if DEFAULT_TABLE_HEIGHT_KEY in info else None
        )
        self._stats = {}
        self.last_completion = None
        self._hand = self._env_hand(info)
        self._planner_options = self._hand_options(self._hand)

    @staticmethod
    def _env_hand(info: Mapping[str, Any]) -> Any:
        """The hand the env's reset ``info`` names (``None``: not said, the 2F-85)."""
        from kdpe_gym.grasping.gripper import get_hand

        return None if info.get("hand") is None else get_hand(str(info["hand"]))

    def _hand_options(self, hand: Any) -> dict[str, Any]:
        """Extra arguments that make the default planner plan for the env's ``hand``."""
        from kdpe_gym.grasping.planner import PlannerConfig, plan_grasps

        if hand is None or self.planner is not plan_grasps:
            return {}
        return {"config": PlannerConfig(hand=hand)}

    def rank(self, candidates: list, completion: Completion, cloud: np.ndarray) -> list:
        """The candidates in the order the agent tries them (the planner's, here)."""
        del completion, cloud
        return candidates

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        """The 10-D grasp for ``observation``."""
        partial = observed_points(observation)
        stats: dict[str, Any] = {"no_candidate": False}
        if len(partial) == 0:
            self._stats = {**stats, "no_candidate": True, "planned": 0, "completed_points": 0}
            return self._empty_grasp()
        given = None
        if self.frame == "ground-truth":
            truth = getattr(self.env, "unwrapped", self.env).normalised_frame()
            given = NormalisedFrame(tuple(float(c) for c in truth.center), float(truth.scale))
        completion = self.completer.complete(partial, seed=self._seed, frame=given)
        self.last_completion = completion
        cloud = (
            np.concatenate([completion.points, partial])
            if self.merge_partial
            else completion.points
        )
        start = time.perf_counter()
        candidates = (
            self.planner(
                cloud,
                viewpoint=None,
                table_height=self._table_height,
                seed=self._planner_seed,
                **self._planner_options,
            )
            if len(cloud)
            else []
        )
        ranked = self.rank(candidates, completion, cloud)
        stats["planning_seconds"] = time.perf_counter() - start
        stats["completion_seconds"] = completion.timings.get("total", 0.0)
        stats["completed_points"] = len(completion.points)
        stats["candidates"] = len(candidates)
        stats["planned"] = int(bool(ranked))
        if completion.empty or not ranked:
            stats["no_candidate"] = True
            action = self._empty_grasp()
        else:
            action = np.asarray(ranked[0].action(), dtype=np.float32)
            stats["chosen_confidence"] = _region_confidence(ranked[0], completion)
        stats.update(self._score_completion(completion))
        self._stats = stats
        return action

    def _empty_grasp(self) -> np.ndarray:
        from kdpe_gym.grasping.agents import TABLE_TOP, empty_grasp

        table = TABLE_TOP if self._table_height is None else self._table_height
        return empty_grasp(table, self._hand)

    def _score_completion(self, completion: Completion) -> dict[str, float]:
        """Jaccard/Chamfer/F-score against the env's ground truth (privileged, reporting only)."""
        if self.env is None:
            return {}
        env = getattr(self.env, "unwrapped", self.env)
        frame = env.normalised_frame()
        truth = frame.to_normalised(env.ground_truth_points(GT_POINTS))
        if completion.empty:
            return {"jaccard": 0.0, "f_score": 0.0}
        return completion_metrics(frame.to_normalised(completion.points), truth)

    def episode_stats(self) -> dict[str, Any]:
        """JSON-safe numbers of the last decision (times, sizes, completion metrics)."""
        return {k: (float(v) if isinstance(v, np.floating) else v) for k, v in self._stats.items()}


def _region_confidence(candidate: Any, completion: Completion) -> float | None:
    """Mean confidence of the completed points in the candidate's closing region."""
    indices = np.asarray(candidate.closing_indices, dtype=np.int64)
    indices = indices[indices < len(completion.confidence)]
    if len(indices) == 0:
        return None
    return float(completion.confidence[indices].mean())


class ConfidenceCompletionGrasp(CompletionGrasp):
    """:class:`CompletionGrasp` whose candidates are re-ranked by the completion's confidence in
    their closing region (see the module docstring for the score)."""

    method = "completion-confidence"

    def __init__(
        self,
        completer: Completer,
        planner: Planner | None = None,
        *,
        confidence_weight: float = 1.0,
        threshold: float | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(completer, planner, **kwargs)
        self.confidence_weight = confidence_weight
        sampling = getattr(completer, "sampling", None)
        self.threshold = (
            threshold if threshold is not None else (sampling.threshold if sampling else 0.5)
        )

    def confidence_bonus(self, candidate: Any, completion: Completion) -> float:
        """``confidence_weight`` × the closing region's confidence, rescaled from [τ, 1] to [0, 1]
        (0 when the region holds no completed point)."""
        confidence = _region_confidence(candidate, completion)
        if confidence is None:
            return 0.0
        span = max(1e-6, 1.0 - self.threshold)
        return self.confidence_weight * float(
            np.clip((confidence - self.threshold) / span, 0.0, 1.0)
        )

    def rank(self, candidates: list, completion: Completion, cloud: np.ndarray) -> list:
        """Candidates by the planner's depth tier, then by planner score plus the confidence
        bonus (ties keep the planner's order). Candidates of another planner that carry no
        ``depth`` all share one tier."""
        from kdpe_gym.grasping.planner import PlannerConfig, rank_tier

        del cloud
        config = self._planner_options.get("config") or PlannerConfig()

        def tier(candidate: Any) -> int:
            depth = getattr(candidate, "depth", None)
            return 0 if depth is None else rank_tier(depth, config)

        scored = [
            (-tier(c), c.score + self.confidence_bonus(c, completion), -i, c)
            for i, c in enumerate(candidates)
        ]
        return [c for *_, c in sorted(scored, key=lambda t: t[:3], reverse=True)]


def _completer(context: AgentContext, method: str) -> Completer:
    if not context.artifact:
        raise MissingInputError(
            f"method {context.method!r} needs a trained {method} checkpoint: pass "
            f"--artifacts {context.method}=PATH (train one with "
            f"`kdpe-gym train-completion --method {method}`)"
        )
    completer = completer_from_checkpoint(context.artifact, dict(context.options))
    if completer.method != method:
        raise MissingInputError(
            f"{context.artifact} holds a {completer.method} model, not {method}"
        )
    return completer


def _frame(context: AgentContext) -> str:
    """The ``frame`` option (see :class:`CompletionGrasp`)."""
    return str(context.options.get("frame", "estimated"))


def build_varley(context: AgentContext) -> CompletionGrasp:
    """Varley et al. completion + planner (``context.artifact``: a varley checkpoint)."""
    return CompletionGrasp(_completer(context, "varley"), env=context.env, frame=_frame(context))


def build_usn(context: AgentContext) -> CompletionGrasp:
    """USN completion (Monte-Carlo dropout mean) + planner (``context.artifact``: a usn
    checkpoint)."""
    return CompletionGrasp(_completer(context, "usn"), env=context.env, frame=_frame(context))


def build_hyper(context: AgentContext) -> CompletionGrasp:
    """HyperCompletion + gradient sampling + planner (``context.artifact``: a hyper checkpoint)."""
    return CompletionGrasp(_completer(context, "hyper"), env=context.env, frame=_frame(context))


def build_hyper_confidence(context: AgentContext) -> ConfidenceCompletionGrasp:
    """As :func:`build_hyper`, candidates re-ranked by confidence (option ``confidence_weight``)."""
    weight = float(context.options.get("confidence_weight", 1.0))
    return ConfidenceCompletionGrasp(
        _completer(context, "hyper"),
        env=context.env,
        confidence_weight=weight,
        frame=_frame(context),
    )
