"""Grasping from a partial view: the env, the GPD-style planner, the agents, shape completion
and the family's benchmark report.

- The env ``kdpe_gym/GraspPartialView-v0`` (:class:`GraspPartialViewEnv`; its module documents
  observations, actions, outcomes and seeding) over object sets (:func:`object_set`,
  :func:`list_models`, :func:`load_model`), splits (:func:`split_of`, :func:`sample_episode`),
  hands (:data:`ROBOTIQ_85`, :data:`PANDA`, :func:`get_hand`) and captured views
  (:func:`render_view` → :class:`SceneView`); grasp actions are 10-D
  (:func:`encode_grasp` / :func:`decode_grasp`: centre | first two rows of the world-from-hand
  rotation | width).
- The planner :func:`plan_grasps` (ranked :class:`GraspCandidate` on any (N, 3) cloud) with
  :class:`PlannerConfig`; the agents :class:`PartialViewGrasp` and :class:`OracleGrasp`.
- Shape completion (:mod:`kdpe_gym.grasping.completion`): data, HyperCompletion, Varley and
  USN, sampling, metrics, training and the completion agents.
- The report (:mod:`kdpe_gym.grasping.report`): grasp success per split and object family, and
  Table 6.1 when completions ran; the family's declaration to the benchmark is
  :mod:`kdpe_gym.grasping.family`.

Names are imported on first use, so ``import kdpe_gym.grasping`` is cheap.
"""

from __future__ import annotations

from kdpe_gym.lazy_exports import lazy_exports

_M = "kdpe_gym.grasping."
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("OracleGrasp", "PartialViewGrasp", "empty_grasp"), _M + "agents"),
    "CameraSpec": _M + "camera",
    **dict.fromkeys(("GraspPartialViewEnv", "decode_grasp", "encode_grasp"), _M + "env"),
    **dict.fromkeys(("OUTCOMES", "GraspResult", "execute_grasp"), _M + "execution"),
    **dict.fromkeys(
        ("HAND", "HANDS", "PANDA", "ROBOTIQ_85", "Hand", "HandGeometry", "HandKinematics"),
        _M + "gripper",
    ),
    "get_hand": _M + "gripper",
    **dict.fromkeys(
        ("ModelInfo", "ObjectModel", "ObjectSet", "list_models", "load_model", "object_set"),
        _M + "objects",
    ),
    **dict.fromkeys(
        (
            "GraspCandidate",
            "PlannerConfig",
            "PlannerInputError",
            "estimate_normals",
            "plan_grasps",
            "voxelize",
        ),
        _M + "planner",
    ),
    **dict.fromkeys(("RECORD_INFO_KEYS", "report_markdown", "report_plots"), _M + "report"),
    **dict.fromkeys(("TABLE_TOP", "GraspScene", "Physics"), _M + "scene"),
    **dict.fromkeys(
        (
            "NUM_VIEWS",
            "SPLITS",
            "TRAIN_VIEWS",
            "sample_episode",
            "split_members",
            "split_of",
            "view_rotation",
        ),
        _M + "splits",
    ),
    **dict.fromkeys(("NormalisedFrame", "SceneView", "render_view"), _M + "views"),
}
"""Public name -> the module defining it."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
