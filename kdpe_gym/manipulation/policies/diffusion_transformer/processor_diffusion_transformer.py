"""Pre/post processors of the ``diffusion_transformer`` policy: those of LeRobot's diffusion.

The transformer changes only the denoising network, so observations and actions are normalized
as for ``diffusion`` (rename, normalize, batch, device; device, unnormalize), on statistics
widened to the config's ``min_range`` (idempotent: already wide ranges are kept). LeRobot's
factory finds :func:`make_diffusion_transformer_pre_post_processors` by naming convention
(``configuration_*`` → ``processor_*``, ``make_<type>_pre_post_processors``).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from kdpe_gym.manipulation.policies.diffusion_min_range.processor_diffusion_min_range import (
    make_diffusion_min_range_pre_post_processors,
)

from .configuration_diffusion_transformer import (
    DiffusionTransformerConfig,
)


def make_diffusion_transformer_pre_post_processors(
    config: DiffusionTransformerConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The (preprocessor, postprocessor) pair for ``config`` with widened ``dataset_stats``."""
    return make_diffusion_min_range_pre_post_processors(config, dataset_stats)
