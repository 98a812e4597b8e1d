"""The grasping family declared to the benchmark: the planner on the partial view, on the
ground truth (oracle) and on each shape completion, reported as grasp success and Table 6.1."""

from __future__ import annotations

from kdpe_gym.contracts.family import FamilySpec, MethodSpec
from kdpe_gym.registry import GRASPING

_GRASP = "kdpe_gym.grasping.agents"
_COMPLETION = "kdpe_gym.grasping.completion.agents"

FAMILY = FamilySpec(
    GRASPING,
    "kdpe_gym.grasping.report",
    ("oracle", "partial"),
    methods=(
        MethodSpec(
            "oracle",
            "Oracle",
            GRASPING,
            f"{_GRASP}:build_oracle",
            artifact="none",
            privileged=True,
            description="planner on the ground-truth cloud (upper bound)",
        ),
        MethodSpec(
            "partial",
            "Partial view",
            GRASPING,
            f"{_GRASP}:build_partial",
            artifact="none",
            description="planner on the observed partial cloud",
        ),
        MethodSpec(
            "varley",
            "Varley et al.",
            GRASPING,
            f"{_COMPLETION}:build_varley",
            artifact="method",
            privileged=True,
            description="voxel completion (Varley et al. 2017), then the planner",
        ),
        MethodSpec(
            "usn",
            "USN",
            GRASPING,
            f"{_COMPLETION}:build_usn",
            artifact="method",
            privileged=True,
            description="Monte-Carlo dropout voxel completion (Lundell et al. 2019)",
        ),
        MethodSpec(
            "hyper",
            "HyperCompletion",
            GRASPING,
            f"{_COMPLETION}:build_hyper",
            artifact="method",
            privileged=True,
            description="hypernetwork implicit completion (the thesis), then the planner",
        ),
        MethodSpec(
            "hyper-confidence",
            "HyperCompletion + confidence",
            GRASPING,
            f"{_COMPLETION}:build_hyper_confidence",
            artifact="method",
            privileged=True,
            description="as hyper, candidates scored by the completion's confidence",
        ),
    ),
)
"""The family's declaration (found through ``registry.FAMILY_DECLARATIONS``)."""
