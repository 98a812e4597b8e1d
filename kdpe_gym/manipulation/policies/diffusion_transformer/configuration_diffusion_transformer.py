"""The ``diffusion_transformer`` LeRobot policy type: Diffusion Policy with a transformer denoiser.

Everything but the denoising network is LeRobot's Diffusion Policy — observation encoders, noise
schedulers, loss, padding mask, optimizer and LR-scheduler presets — so the config subclasses
``DiffusionConfig`` and adds the transformer's sizes. The defaults are Diffusion Policy's
transformer settings (``train_diffusion_transformer_*_workspace.yaml``: 8 layers, 4 heads,
256-wide tokens, no embedding dropout, attention dropout 0.3, causal attention).

``down_dims`` (the UNet's stage widths) is unused; its default is empty so LeRobot's check that
the horizon divides by the UNet's downsampling factor places no constraint on the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

from kdpe_gym.manipulation.policies.image_encoders import (
    DEFAULT_COMPACT_CHANNELS,
    check_image_encoder,
)
from kdpe_gym.manipulation.policies.normalization import DEFAULT_MIN_RANGE

POLICY_TYPE = "diffusion_transformer"


@PreTrainedConfig.register_subclass(POLICY_TYPE)
@dataclass
class DiffusionTransformerConfig(DiffusionConfig):
    """``DiffusionConfig`` plus the transformer denoiser's sizes.

    Attributes:
        n_layer: transformer decoder layers.
        n_head: attention heads per layer (must divide ``n_emb``).
        n_emb: token width (even).
        p_drop_emb: dropout on the action and conditioning embeddings.
        p_drop_attn: dropout inside each decoder layer.
        causal_attn: action token ``t`` attends only to earlier action tokens and to the
            observation steps up to its own (see :mod:`.denoiser`).
        min_range: smallest ``max - min`` the processors keep per min-max normalized dimension
            (as for ``diffusion_min_range``), so ``lerobot-train`` trains this type as well.
        image_encoder, compact_channels: the camera encoder, as for ``diffusion_min_range``
            (:mod:`kdpe_gym.manipulation.policies.image_encoders`).
    """

    down_dims: tuple[int, ...] = ()
    n_layer: int = 8
    n_head: int = 4
    n_emb: int = 256
    p_drop_emb: float = 0.0
    p_drop_attn: float = 0.3
    causal_attn: bool = True
    min_range: float = DEFAULT_MIN_RANGE
    do_mask_loss_for_padding: bool = True
    pretrained_backbone_weights: str | None = None
    image_encoder: str = "resnet"
    compact_channels: tuple[int, ...] = DEFAULT_COMPACT_CHANNELS

    def __post_init__(self) -> None:
        super().__post_init__()
        check_image_encoder(self)
        if self.n_layer < 1 or self.n_head < 1:
            raise ValueError(
                f"n_layer and n_head must be positive, got n_layer={self.n_layer}, "
                f"n_head={self.n_head}"
            )
        if self.n_emb % self.n_head or self.n_emb % 2:
            raise ValueError(
                f"n_emb ({self.n_emb}) must be even and divisible by n_head ({self.n_head})"
            )
        for name in ("p_drop_emb", "p_drop_attn"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {value}")
