"""Shape completion for grasping: (partial, complete) data from the grasp env, the
confidence-guided hypernetwork (HyperCompletion) and the voxel baselines (Varley, USN), gradient
sampling, metrics (Jaccard on the 40³ grid, Chamfer, F-score), training, completers and the
completion grasp agents.

Names are imported on first use, so ``import kdpe_gym.grasping.completion`` is cheap.
"""

from __future__ import annotations

from kdpe_gym.lazy_exports import lazy_exports

_M = "kdpe_gym.grasping.completion."
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("CompletionGrasp", "ConfidenceCompletionGrasp"), _M + "agents"),
    **dict.fromkeys(
        (
            "Completer",
            "Completion",
            "HyperCompleter",
            "VoxelCompleter",
            "completer_from_checkpoint",
        ),
        _M + "completers",
    ),
    **dict.fromkeys(("CompletionDataset", "DataPlan", "generate_dataset"), _M + "data"),
    **dict.fromkeys(
        ("chamfer_distances", "completion_metrics", "f_score", "grid_jaccard", "jaccard"),
        _M + "metrics",
    ),
    **dict.fromkeys(("CompletionPreset", "SamplingConfig", "get_preset"), _M + "presets"),
    **dict.fromkeys(("SampledCloud", "gradient_sampling", "grid_sampling"), _M + "sampling"),
    **dict.fromkeys(("TrainingResult", "train_completion"), _M + "training"),
}
"""Public name -> the module defining it."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
