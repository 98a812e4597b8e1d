"""Visualise kdpe-gym: rerun recordings of populations, KDPE densities, grasps and datasets.

The Python API logs into any :class:`rerun.RecordingStream`, so it drops into your own loops:

- :func:`log_population` — all N trajectories of a decision as line strips with orientation
  frames and gripper states, coloured by a score, the chosen one highlighted;
- :func:`log_decision_record` — a :class:`~kdpe_gym.manipulation.wrappers.policies.DecisionRecord`
as it is;
- :func:`log_point_cloud` — a cloud with its colours or a per-point confidence;
- :func:`log_grasps` — candidate grasps as gripper outlines, the chosen one highlighted;
- :func:`replay_rollout` + :class:`RolloutLogger` — a policy rollout replayed from its seeds;
- :func:`decision_png` / :func:`grasp_png` / :func:`demos_png` — the same pictures as static
  matplotlib PNGs.

``kdpe-gym view rollout|dataset|grasp`` (:mod:`kdpe_gym.viz.commands`) wraps them on the
command line.
"""

from kdpe_gym.viz.colors import ScoreScale, score_colors
from kdpe_gym.viz.logging import (
    HandGeometry,
    gripper_outline,
    log_decision_record,
    log_eef,
    log_grasps,
    log_point_cloud,
    log_population,
    log_world_frame,
)
from kdpe_gym.viz.population import (
    PopulationView,
    bandwidth_grid,
    score_population,
    trajectory_poses,
)
from kdpe_gym.viz.recording import open_recording
from kdpe_gym.viz.rollout import RolloutLogger, RolloutSettings, replay_rollout
from kdpe_gym.viz.static import Panel, decision_png, demos_png, grasp_png

__all__ = [
    "HandGeometry",
    "Panel",
    "PopulationView",
    "RolloutLogger",
    "RolloutSettings",
    "ScoreScale",
    "bandwidth_grid",
    "decision_png",
    "demos_png",
    "grasp_png",
    "gripper_outline",
    "log_decision_record",
    "log_eef",
    "log_grasps",
    "log_point_cloud",
    "log_population",
    "log_world_frame",
    "open_recording",
    "replay_rollout",
    "score_colors",
    "score_population",
    "trajectory_poses",
]
