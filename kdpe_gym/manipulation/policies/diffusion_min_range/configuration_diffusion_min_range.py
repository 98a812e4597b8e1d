"""The ``diffusion_min_range`` LeRobot policy type: ``DiffusionConfig`` plus ``min_range``.

Defaults differ from LeRobot's ``diffusion`` where the thesis setting needs it: padded action
steps are masked out of the loss and no pretrained vision backbone is downloaded. Image
policies choose their camera encoder (``image_encoder``,
:mod:`kdpe_gym.manipulation.policies.image_encoders`):
LeRobot's ResNet (default) or a compact CNN sized for a CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

from kdpe_gym.manipulation.policies.image_encoders import (
    DEFAULT_COMPACT_CHANNELS,
    check_image_encoder,
)
from kdpe_gym.manipulation.policies.normalization import DEFAULT_MIN_RANGE

POLICY_TYPE = "diffusion_min_range"


@PreTrainedConfig.register_subclass(POLICY_TYPE)
@dataclass
class DiffusionMinRangeConfig(DiffusionConfig):
    """``DiffusionConfig`` whose min-max statistics span at least ``min_range``.

    Attributes:
        min_range: smallest ``max - min`` kept per min-max normalized dimension (data units).
        image_encoder: ``"resnet"`` (LeRobot's ``DiffusionRgbEncoder`` on ``vision_backbone``)
            or ``"compact"``
            (:class:`~kdpe_gym.manipulation.policies.image_encoders.CompactRgbEncoder`).
        compact_channels: output channels of the compact CNN's convolutions (``"compact"``
            only).
    """

    min_range: float = DEFAULT_MIN_RANGE
    do_mask_loss_for_padding: bool = True
    pretrained_backbone_weights: str | None = None
    image_encoder: str = "resnet"
    compact_channels: tuple[int, ...] = DEFAULT_COMPACT_CHANNELS

    def __post_init__(self) -> None:
        super().__post_init__()
        if not math.isfinite(self.min_range) or self.min_range <= 0:
            raise ValueError(f"min_range must be a positive number, got {self.min_range}")
        check_image_encoder(self)
