"""Camera encoders of kdpe-gym's diffusion policy types: LeRobot's ResNet or a compact CNN.

``image_encoder`` in a policy config picks the network that turns each camera image into the
feature vector the denoiser is conditioned on:

- ``"resnet"`` (default): LeRobot's ``DiffusionRgbEncoder``, a torchvision ResNet
  (``vision_backbone``, ResNet-18 by default) with spatial softmax, as in Diffusion Policy;
- ``"compact"``: :class:`CompactRgbEncoder`, a four-layer CNN with LeRobot's spatial softmax,
  the size of the small encoders of robomimic's image policies and Diffusion Policy's CNN
  variants, cheap enough to train on a 2-core CPU.

Both share LeRobot's preprocessing (``resize_shape``, ``crop_shape``: a random crop while
training, the centre crop in eval mode), its spatial softmax (``spatial_softmax_num_keypoints``
keypoints) and its final ``Linear + ReLU``: :class:`CompactRgbEncoder` subclasses
``DiffusionRgbEncoder`` and inherits its ``forward``; only the backbone differs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torchvision
from lerobot.policies.diffusion.modeling_diffusion import DiffusionRgbEncoder, SpatialSoftmax
from lerobot.policies.utils import get_output_shape
from torch import nn

IMAGE_ENCODERS = ("resnet", "compact")
"""Values of a config's ``image_encoder``."""

DEFAULT_COMPACT_CHANNELS = (32, 32, 32, 32)
"""Output channels of the compact CNN's convolutions (see :class:`CompactRgbEncoder`)."""

GROUP_SIZE = 16
"""Channels per GroupNorm group, LeRobot's choice when it swaps BatchNorm for GroupNorm."""


def check_image_encoder(config: Any) -> None:
    """Raise ``ValueError`` unless ``config``'s image-encoder fields describe a buildable one.

    Checks ``image_encoder`` (one of :data:`IMAGE_ENCODERS`) and, for ``"compact"``, its
    ``compact_channels`` (positive; multiples of :data:`GROUP_SIZE` with ``use_group_norm``)
    and that no pretrained weights are asked for (the compact CNN has none).
    """
    if config.image_encoder not in IMAGE_ENCODERS:
        raise ValueError(
            f"image_encoder must be one of {IMAGE_ENCODERS}, got {config.image_encoder!r}"
        )
    if config.image_encoder != "compact":
        return
    channels = tuple(config.compact_channels)
    if not channels or any(c < 1 for c in channels):
        raise ValueError(f"compact_channels must be positive integers, got {channels}")
    if config.use_group_norm and any(c % GROUP_SIZE for c in channels):
        raise ValueError(
            f"compact_channels must be multiples of {GROUP_SIZE} with use_group_norm (one "
            f"GroupNorm group per {GROUP_SIZE} channels), got {channels}"
        )
    if config.pretrained_backbone_weights:
        raise ValueError(
            "the compact image encoder has no pretrained weights; set "
            "pretrained_backbone_weights=None"
        )


def compact_backbone(channels: Sequence[int], group_norm: bool, in_channels: int = 3) -> nn.Module:
    """The compact CNN: one ``conv → norm → ReLU`` block per entry of ``channels``.

    The first convolution is 5×5 with stride 2, the second 3×3 with stride 2, the others 3×3
    with stride 1, all padded to keep ``ceil(size / stride)``: a 76×76 crop becomes a 19×19
    feature map, fine enough for spatial-softmax keypoints. The norm is GroupNorm (one group per
    :data:`GROUP_SIZE` channels) with ``group_norm``, else BatchNorm, as LeRobot's option.
    """
    layers: list[nn.Module] = []
    previous = in_channels
    for i, width in enumerate(channels):
        kernel, stride = (5, 2) if i == 0 else (3, 2) if i == 1 else (3, 1)
        norm = nn.GroupNorm(width // GROUP_SIZE, width) if group_norm else nn.BatchNorm2d(width)
        layers += [nn.Conv2d(previous, width, kernel, stride, kernel // 2), norm, nn.ReLU()]
        previous = width
    return nn.Sequential(*layers)


class CompactRgbEncoder(DiffusionRgbEncoder):
    """LeRobot's ``DiffusionRgbEncoder`` with :func:`compact_backbone` in place of the ResNet.

    Same attributes and ``forward`` as LeRobot's (resize, crop, backbone, spatial softmax,
    ``Linear + ReLU``), so the policy's conditioning code treats it like the ResNet encoder.
    """

    def __init__(self, config: Any) -> None:
        nn.Module.__init__(self)  # DiffusionRgbEncoder.__init__ would build a torchvision ResNet
        self.resize = (
            torchvision.transforms.Resize(config.resize_shape) if config.resize_shape else None
        )
        self.do_crop = config.crop_shape is not None
        if self.do_crop:
            self.center_crop = torchvision.transforms.CenterCrop(config.crop_shape)
            self.maybe_random_crop = (
                torchvision.transforms.RandomCrop(config.crop_shape)
                if config.crop_is_random
                else self.center_crop
            )
        channels, height, width = next(iter(config.image_features.values())).shape
        self.backbone = compact_backbone(config.compact_channels, config.use_group_norm, channels)
        size = config.crop_shape or config.resize_shape or (height, width)
        feature_map = get_output_shape(self.backbone, (1, channels, *size))[1:]
        keypoints = config.spatial_softmax_num_keypoints
        self.pool = SpatialSoftmax(feature_map, num_kp=keypoints)
        self.feature_dim = keypoints * 2
        self.out = nn.Linear(keypoints * 2, self.feature_dim)
        self.relu = nn.ReLU()


def make_rgb_encoder(config: Any) -> nn.Module:
    """The camera encoder ``config.image_encoder`` names (one camera's; see module doc)."""
    if config.image_encoder == "compact":
        return CompactRgbEncoder(config)
    return DiffusionRgbEncoder(config)
