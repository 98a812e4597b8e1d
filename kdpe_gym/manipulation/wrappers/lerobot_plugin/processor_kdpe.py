"""Processors of the ``kdpe`` policy: add a batch dimension and move to the device.

No normalization here — the diffusion sampler applies the checkpoint's own statistics, so the
selector works on unnormalized (physical) actions and the env receives them unchanged.
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline
from lerobot.processor.batch_processor import AddBatchDimensionProcessorStep
from lerobot.processor.device_processor import DeviceProcessorStep
from lerobot.processor.factory import make_policy_processor_pipelines

from kdpe_gym.manipulation.wrappers.lerobot_plugin.configuration_kdpe import KDPESelectionConfig


def make_kdpe_pre_post_processors(
    config: KDPESelectionConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """The (preprocessor, postprocessor) pair LeRobot's factory looks up for ``kdpe``.

    ``dataset_stats`` is accepted for LeRobot's factory signature and unused: normalization
    lives in the diffusion checkpoint the policy loads.
    """
    del dataset_stats
    return make_policy_processor_pipelines(
        input_steps=[AddBatchDimensionProcessorStep(), DeviceProcessorStep(device=config.device)],
        output_steps=[DeviceProcessorStep(device="cpu")],
    )
