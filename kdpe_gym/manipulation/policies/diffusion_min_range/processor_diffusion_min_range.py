"""Pre/post processors of ``diffusion_min_range``: LeRobot diffusion's, on widened statistics.

LeRobot's factory finds :func:`make_diffusion_min_range_pre_post_processors` by naming
convention and passes the dataset's statistics (``lerobot-train`` passes ``dataset.meta.stats``).
The widened statistics are what the saved processors store, so a checkpoint normalizes the same
way wherever it is loaded.
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from kdpe_gym.manipulation.policies.diffusion_min_range.configuration_diffusion_min_range import (
    DiffusionMinRangeConfig,
)
from kdpe_gym.manipulation.policies.normalization import widen_for_config


def make_diffusion_min_range_pre_post_processors(
    config: DiffusionMinRangeConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The (preprocessor, postprocessor) pair for ``config`` with widened ``dataset_stats``."""
    return make_diffusion_pre_post_processors(
        config, widen_for_config(dataset_stats, config, config.min_range)
    )
