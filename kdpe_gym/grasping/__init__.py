"""Grasp planning for the grasp-from-partial-view env: a GPD-style antipodal planner and agents.

API note (stable):

- ``plan_grasps(points, *, viewpoint=None, table_height=None, config=None, seed=0)
  -> list[GraspCandidate]`` (:mod:`kdpe_gym.grasping.planner`): ranked best first, on any
  (N, 3) world-frame cloud — partial (give ``viewpoint``, the camera position, so normals face
  it), completed or ground truth (``viewpoint=None``: normals outward, both hand sides tried).
  ``table_height`` rejects hands that would pass below the table. A candidate has ``.centre``,
  ``.rotation`` (columns approach, closing axis, hand axis), ``.width``, ``.pose`` (4×4),
  ``.action()`` (the env's 10-D grasp), ``.score`` and its parts (``.antipodal`` 0/1/2,
  ``.quality``, ``.centring``, ``.depth``, ``.num_viable``), and ``.closing_indices``: indices
  into the *input* cloud of the points inside the closing region (re-score candidates by
  per-point confidence with them). Too few finite points → ``[]``; a non-(N, 3) array →
  :class:`PlannerInputError`. Parameters: :class:`PlannerConfig` (GPD's defaults).
- Agents: ``PartialViewGrasp(config=None)`` and ``OracleGrasp(env)`` with ``reset(seed, info)``,
  ``act(obs)``, ``predict(obs)``, ``episode_stats()``; registry builders
  ``agents.build_partial(context)`` / ``agents.build_oracle(context)``.
- Report: :mod:`kdpe_gym.grasping.report` (``RECORD_INFO_KEYS``, ``report_markdown(records)``,
  ``report_plots(records, out_dir)``).
"""

from kdpe_gym.grasping.agents import OracleGrasp, PartialViewGrasp, empty_grasp
from kdpe_gym.grasping.planner import (
    GraspCandidate,
    PlannerConfig,
    PlannerInputError,
    estimate_normals,
    plan_grasps,
    voxelize,
)

__all__ = [
    "GraspCandidate",
    "OracleGrasp",
    "PartialViewGrasp",
    "PlannerConfig",
    "PlannerInputError",
    "empty_grasp",
    "estimate_normals",
    "plan_grasps",
    "voxelize",
]
