"""Pre/post processors of the ``diffusion_transformer`` policy: those of LeRobot's diffusion.

The transformer changes only the denoising network, so observations and actions are normalized
exactly as for ``diffusion`` (rename, normalize, batch, device; device, unnormalize). LeRobot's
factory finds :func:`make_diffusion_transformer_pre_post_processors` by naming convention
(``configuration_*`` → ``processor_*``, ``make_<type>_pre_post_processors``).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors
from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from kdpe_gym.policies.diffusion_transformer.configuration_diffusion_transformer import (
    DiffusionTransformerConfig,
)


def make_diffusion_transformer_pre_post_processors(
    config: DiffusionTransformerConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The (preprocessor, postprocessor) pair for ``config`` with ``dataset_stats``."""
    return make_diffusion_pre_post_processors(config, dataset_stats)
