"""Grasp agents for ``kdpe_gym/GraspPartialView-v0``: the planner on the observed cloud, and on the
ground truth (the oracle), in the package's agent shape (``reset`` / ``act`` / SB3 ``predict``).

- :class:`PartialViewGrasp` plans on ``observation["points"]`` with normals flipped toward the
  camera (``observation["camera_pose"]``) and the table plane from the env's reset ``info``
  (``table_height``; without it, the lowest observed point).
- :class:`OracleGrasp` plans on :data:`ORACLE_POINTS` points of the complete surface read from
  the env it is given (privileged: ``env.unwrapped.ground_truth_points``), normals oriented
  outward and the hand tried from both sides. It is the upper bound that says whether the
  simulator and the planner are sound.

Both plan for the env's hand (the 2F-85 or the Panda hand): :class:`PartialViewGrasp` reads its
name from the reset ``info`` (``info["hand"]``), :class:`OracleGrasp` from the env it is given
(``env.unwrapped.hand``); without either, the hand of the agent's ``config`` (the 2F-85 by
default). Both execute the top-ranked candidate. When the planner returns nothing (an empty or
degenerate cloud, nothing that fits), the agent answers a **recorded failure**: a valid grasp
in the air :data:`EMPTY_GRASP_HEIGHT` above the table, which the env reports as ``missed``;
``episode_stats()["planned"]`` is then 0. The planner's sample seed is derived from the
episode's seed and the agent's ``selector_seed``, never from a global generator.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

import numpy as np

from kdpe_gym.contracts.agent import AgentContext, SB3Predict
from kdpe_gym.grasping.gripper import Hand, get_hand
from kdpe_gym.grasping.planner import GraspCandidate, PlannerConfig, plan_grasps
from kdpe_gym.grasping.scene import TABLE_TOP

ORACLE_POINTS = 8192
"""Ground-truth surface points the oracle plans on (the planner voxelises them at 3 mm)."""

EMPTY_GRASP_HEIGHT = 0.5
"""Height above the table of the recorded-failure grasp (metres): nothing is there."""


EMPTY_GRASP_WIDTH = 0.08
"""Opening of the recorded-failure grasp (metres), capped at the hand's."""


def empty_grasp(table_height: float = TABLE_TOP, hand: Hand | None = None) -> np.ndarray:
    """The recorded-failure action: a top-down, open grasp in empty air (→ ``missed``), 80 mm
    wide or ``hand``'s full opening if narrower (the Panda's 79 mm), so every hand's env
    accepts it."""
    rot = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]).T  # approach -z
    centre = np.array([0.0, 0.0, table_height + EMPTY_GRASP_HEIGHT])
    width = min(EMPTY_GRASP_WIDTH, (hand or get_hand("robotiq85")).geometry.max_width)
    return np.concatenate([centre, rot[0], rot[1], [width]]).astype(np.float32)


class PartialViewGrasp(SB3Predict):
    """The GPD-style planner on the observed partial cloud (see the module docstring).

    Args:
        config: planner parameters.
        selector_seed: extra seed mixed into each episode's planner seed.
    """

    def __init__(self, config: PlannerConfig | None = None, selector_seed: int = 0) -> None:
        self.config = config or PlannerConfig()
        self._default_hand = self.config.hand
        self.selector_seed = int(selector_seed)
        self._seed = 0
        self._table: float | None = None
        self.candidates: list[GraspCandidate] = []
        self._stats: dict[str, Any] = {}

    def reset(self, seed: int | None = None, info: Mapping[str, Any] | None = None) -> None:
        """Start an episode: remember its seed, the table height and the hand from the reset
        ``info``."""
        self._seed = 0 if seed is None else int(seed)
        self._table = None
        if info is not None and info.get("table_height") is not None:
            self._table = float(np.asarray(info["table_height"]).reshape(-1)[0])
        hand = self._env_hand(info)
        if hand is not self.config.hand:
            self.config = replace(self.config, hand=hand)
        self.candidates = []
        self._stats = {}

    def _env_hand(self, info: Mapping[str, Any] | None) -> Hand:
        """The hand the env grasps with (its reset ``info`` says), else the config's."""
        name = None if info is None else info.get("hand")
        return self._default_hand if name is None else get_hand(str(name))

    @property
    def hand(self) -> Hand:
        """The hand the agent plans for now."""
        return self.config.hand

    def _planner_seed(self) -> int:
        state = np.random.SeedSequence([self._seed, self.selector_seed, 14]).generate_state(1)
        return int(state[0])

    def _cloud(self, observation: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray | None]:
        points = np.asarray(observation["points"], dtype=np.float64)
        pose = observation.get("camera_pose")
        viewpoint = None if pose is None else np.asarray(pose, dtype=np.float64)[:3, 3]
        return points, viewpoint

    def _table_height(self, points: np.ndarray) -> float | None:
        if self._table is not None:
            return self._table
        finite = points[np.all(np.isfinite(points), axis=1)]
        return float(finite[:, 2].min()) if len(finite) else None

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        """The top candidate's 10-D grasp, or :func:`empty_grasp` when there is none."""
        points, viewpoint = self._cloud(observation)
        table = self._table_height(points)
        start = time.perf_counter()
        self.candidates = plan_grasps(
            points,
            viewpoint=viewpoint,
            table_height=table,
            config=self.config,
            seed=self._planner_seed(),
        )
        elapsed = time.perf_counter() - start
        best = self.candidates[0] if self.candidates else None
        self._stats = {
            "planned": int(best is not None),
            "candidates": len(self.candidates),
            "plan_time": elapsed,
            "grasp_score": float(best.score) if best else None,
            "grasp_antipodal": int(best.antipodal) if best else None,
            "grasp_width": float(best.width) if best else None,
        }
        if best is None:
            return empty_grasp(TABLE_TOP if table is None else table, self.config.hand)
        return best.action()

    def episode_stats(self) -> dict[str, Any]:
        """JSON-safe numbers of the last plan (merged into benchmark records)."""
        return dict(self._stats)


class OracleGrasp(PartialViewGrasp):
    """The planner on the complete ground-truth surface of the env's object (privileged).

    Args:
        env: the env (or a wrapper of it) the agent acts in; read through ``env.unwrapped``.
        config: planner parameters.
        num_points: ground-truth points planned on.
        selector_seed: extra seed mixed into each episode's planner seed.
    """

    def __init__(
        self,
        env: Any,
        config: PlannerConfig | None = None,
        num_points: int = ORACLE_POINTS,
        selector_seed: int = 0,
    ) -> None:
        super().__init__(config, selector_seed)
        if env is None or not hasattr(env.unwrapped, "ground_truth_points"):
            raise ValueError(
                "OracleGrasp needs the GraspPartialView env it acts in (it reads the ground "
                "truth from env.unwrapped); pass env=..."
            )
        self.env = env
        self.num_points = int(num_points)
        env_hand = getattr(env.unwrapped, "hand", None)
        if isinstance(env_hand, Hand) and env_hand is not self.config.hand:
            self.config = replace(self.config, hand=env_hand)

    def _env_hand(self, info: Mapping[str, Any] | None) -> Hand:
        """The hand of the env the oracle reads (its ``hand`` attribute), else the reset
        ``info``'s, else the config's."""
        env_hand = getattr(self.env.unwrapped, "hand", None)
        return env_hand if isinstance(env_hand, Hand) else super()._env_hand(info)

    def _cloud(self, observation: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray | None]:
        del observation
        return np.asarray(self.env.unwrapped.ground_truth_points(self.num_points)), None


def _config_from(options: Mapping[str, Any]) -> PlannerConfig:
    """A :class:`PlannerConfig` from ``options["planner"]`` (a dict of its fields), if any."""
    given = dict(options.get("planner") or {})
    known = {f.name for f in fields(PlannerConfig)} - {"hand"}
    unknown = set(given) - known
    if unknown:
        raise ValueError(
            f"unknown planner options {sorted(unknown)}; known: {', '.join(sorted(known))}"
        )
    return replace(PlannerConfig(), **given)


def build_partial(context: AgentContext) -> PartialViewGrasp:
    """Method-registry builder of ``partial`` (reads ``context.options["planner"]``)."""
    return PartialViewGrasp(_config_from(context.options), selector_seed=context.selector_seed)


def build_oracle(context: AgentContext) -> OracleGrasp:
    """Method-registry builder of ``oracle``: needs ``context.env`` (privileged)."""
    if context.env is None:
        raise ValueError("the oracle grasp method is privileged: its context needs env=")
    return OracleGrasp(
        context.env, _config_from(context.options), selector_seed=context.selector_seed
    )
