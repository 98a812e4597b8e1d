"""Named training configurations: ``paper`` (the thesis' settings), ``cpu-small`` and
``cpu-image``.

All train LeRobot's Diffusion Policy with absolute 10-D actions, horizon 16, two observation
steps and eight executed actions. ``paper`` follows the thesis (Table 8.4: 80k steps, Adam 1e-4,
betas (0.95, 0.999), weight decay 1e-6, DDPM with 100 steps). ``cpu-small`` is sized for a
2-core CPU: a 4.6 M-parameter UNet (down_dims 64/128/256) trained for 3000 steps at batch 64,
the configuration of a quick Lift trial (54/60 successes), evaluated with DDIM 10 steps.

Each preset also sizes the ``transformer`` backbone
(``kdpe_gym.manipulation.policies.diffusion_transformer``);
the optimizer, schedule and chunk geometry are shared by both backbones. ``paper`` uses Diffusion
Policy's transformer (Chi et al. 2023, ``train_diffusion_transformer_*_workspace.yaml``: 8 layers,
4 heads, 256-wide tokens, attention dropout 0.3, causal attention; 9.0 M parameters on Lift's
low-dimensional observations). ``cpu-small`` uses 4 layers, 4 heads and 128-wide tokens (1.2 M
parameters) with attention dropout 0.1.

``cpu-image`` trains image policies (robot state + cameras, ``--observations image``) on a
2-core CPU: ``cpu-small``'s UNet and optimizer with the compact camera encoder
(:class:`kdpe_gym.manipulation.policies.image_encoders.CompactRgbEncoder`: convolutions of 32, 32,
32 and 32
channels, GroupNorm, LeRobot's spatial softmax with 32 keypoints, one encoder per camera) in
place of LeRobot's ResNet-18, on 84×84 cameras randomly cropped to 76×76 (robomimic's and
Diffusion Policy's image setting). Its steps come from the per-step time measured here
(:data:`CPU_IMAGE_STEP_SECONDS`) so that training fits 60 minutes on one core.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from kdpe_gym.manipulation.policies.image_encoders import DEFAULT_COMPACT_CHANNELS, IMAGE_ENCODERS
from kdpe_gym.manipulation.policies.normalization import DEFAULT_MIN_RANGE


@dataclass(frozen=True)
class TrainingPreset:
    """Everything that defines one training run except the data and the output folder.

    Attributes:
        name: preset name on the command line.
        steps: optimizer steps.
        batch_size: samples per step.
        down_dims: UNet stage widths (``cnn`` backbone).
        n_layer, n_head, n_emb: transformer decoder layers, heads and token width
            (``transformer`` backbone).
        p_drop_emb, p_drop_attn: transformer dropout on the embeddings / inside the layers.
        causal_attn: causal self- and cross-attention masks in the transformer.
        image_encoder: camera encoder of image policies: ``"resnet"`` (LeRobot's ResNet-18) or
            ``"compact"``
            (:class:`kdpe_gym.manipulation.policies.image_encoders.CompactRgbEncoder`).
        compact_channels: convolution widths of the compact encoder.
        image_size: the camera size (square, pixels) the preset is sized for; the trainer
            refuses image datasets of another size. ``None``: any size.
        crop_size: side of the random training crop (centre crop at evaluation); ``None``:
            90 % of the camera size.
        lr, betas, weight_decay, warmup_steps: Adam and its cosine schedule with warm-up.
        num_train_timesteps: diffusion steps of the training schedule (DDPM).
        eval_scheduler, eval_inference_steps: the checkpoint's default denoising at evaluation
            (callers may override both when they load it).
        horizon, n_obs_steps, n_action_steps: the action-chunk geometry.
        save_freq: steps between resumable checkpoints.
        min_range: smallest min-max range kept per normalized dimension.
        mask_padding: exclude copy-padded steps past an episode's end from the loss.
        seed: training seed (weights, data order, diffusion noise).
    """

    name: str
    steps: int
    batch_size: int
    down_dims: tuple[int, ...]
    n_layer: int = 8
    n_head: int = 4
    n_emb: int = 256
    p_drop_emb: float = 0.0
    p_drop_attn: float = 0.3
    causal_attn: bool = True
    image_encoder: str = "resnet"
    compact_channels: tuple[int, ...] = DEFAULT_COMPACT_CHANNELS
    image_size: int | None = None
    crop_size: int | None = None
    lr: float = 1e-4
    betas: tuple[float, float] = (0.95, 0.999)
    weight_decay: float = 1e-6
    warmup_steps: int = 500
    num_train_timesteps: int = 100
    eval_scheduler: str = "DDIM"
    eval_inference_steps: int = 10
    horizon: int = 16
    n_obs_steps: int = 2
    n_action_steps: int = 8
    save_freq: int = 1000
    min_range: float = DEFAULT_MIN_RANGE
    mask_padding: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.image_encoder not in IMAGE_ENCODERS:
            raise ValueError(
                f"image_encoder must be one of {IMAGE_ENCODERS}, got {self.image_encoder!r}"
            )
        for name in ("image_size", "crop_size"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be a positive number of pixels, got {value}")
        if None not in (self.image_size, self.crop_size) and self.crop_size > self.image_size:
            raise ValueError(
                f"crop_size ({self.crop_size}) must not exceed image_size ({self.image_size})"
            )

    def with_overrides(self, **changes) -> TrainingPreset:
        """A copy with some fields replaced (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


_CPU_SMALL = TrainingPreset(
    name="cpu-small",
    steps=3000,
    batch_size=64,
    down_dims=(64, 128, 256),
    n_layer=4,
    n_head=4,
    n_emb=128,
    p_drop_attn=0.1,
    save_freq=500,
)

PRESETS: dict[str, TrainingPreset] = {
    "cpu-small": _CPU_SMALL,
    # cpu-small's networks and optimizer with the compact camera encoder (see the module doc).
    "cpu-image": replace(
        _CPU_SMALL,
        name="cpu-image",
        steps=4500,
        image_encoder="compact",
        compact_channels=(32, 32, 32, 32),
        image_size=84,
        crop_size=76,
    ),
    "paper": TrainingPreset(
        name="paper",
        steps=80_000,
        batch_size=64,
        down_dims=(512, 1024, 2048),
        n_layer=8,
        n_head=4,
        n_emb=256,
        p_drop_emb=0.0,
        p_drop_attn=0.3,
        causal_attn=True,
        eval_scheduler="DDPM",
        eval_inference_steps=100,
        save_freq=10_000,
    ),
}

CPU_IMAGE_STEP_SECONDS = 0.6
"""Seconds of one ``cpu-image`` step on one core of this CPU (batch 64, two 84×84 cameras, one
torch thread), from ``benchmarks/image_policy.py``: 0.59 s with the windows in memory (the
default data path: every frame decoded once), against 1.48 s through LeRobot's DataLoader, which
decodes each sample again (0.92 s per batch of its own). ``steps`` times this is at most 60
minutes on one core, leaving the other free (README, "Image policies on this CPU")."""


def get_preset(name: str) -> TrainingPreset:
    """The preset called ``name``; raises with the list of known presets otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}") from None
