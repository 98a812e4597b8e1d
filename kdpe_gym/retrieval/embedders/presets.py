"""Named configurations of ``kdpe-gym train-embedder``: architecture plus optimisation.

- ``cpu-small`` (the default, the demo's): a 2.0 M-parameter CNN on 48×48 images and a
  2-layer, 128-wide text transformer over 64 tokens (6.7 M parameters, 6.3 M of them the BPE
  token table, mostly rows the captions never use; 8.7 M in all), 600 steps at batch 64; sized
  for ≤ 20 min on one core of an otherwise idle 2-core CPU.
- ``cpu-base``: the preset for science on a CPU: a 3.1 M-parameter CNN on 64×64 images and a
  3-layer, 160-wide text transformer, 3000 steps at batch 128, with caption-preserving
  augmentations; ≈ 1.6 s a step on 2 cores, so ≈ 80 min (≤ 2 h with validation; the results
  pages say what it took and show its validation curve).
- ``gpu-base``: a wider, deeper model at 96×96 for a GPU (not measured here).
- ``tiny``: a few-second model for tests; it learns nothing useful.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders.model import DualEncoderConfig


@dataclass(frozen=True)
class EmbedderPreset:
    """One training run's settings apart from the data and the output folder.

    Attributes:
        name: preset name on the command line.
        model: the architecture.
        steps: optimizer steps.
        batch_size: image/caption pairs per step (the contrastive negatives).
        lr: peak AdamW learning rate, reached after ``warmup_steps`` and cosine-decayed to 0.
        weight_decay: AdamW weight decay on weight matrices (not on norms, biases, positions,
            token embeddings or the temperature).
        warmup_steps: linear warm-up length.
        jitter: pixels of random translation (reflect-padded crop) applied to training images.
        crop_scale: smallest side share of the random crop (resized back); 1 turns it off.
        brightness: brightness factors are drawn in ``1 ± brightness`` (0: off).
        contrast: contrast factors are drawn in ``1 ± contrast`` (0: off).
        flip: flip pairs whose caption allows it, with probability 1/2.
        save_every: steps between resumable checkpoints.
        seed: seed of the weights' initialisation, the batch draws and the augmentation.
    """

    name: str
    model: DualEncoderConfig = field(default_factory=DualEncoderConfig)
    steps: int = 600
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 0.05
    warmup_steps: int = 100
    jitter: int = 3
    crop_scale: float = 1.0
    brightness: float = 0.0
    contrast: float = 0.0
    flip: bool = False
    save_every: int = 100
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "save_every"):
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be positive, got {getattr(self, name)}")
        if self.batch_size < 2:
            raise InputError("batch_size must be at least 2 (contrastive negatives)")
        if not 0.0 < self.crop_scale <= 1.0:
            raise InputError(f"crop_scale must lie in (0, 1], got {self.crop_scale}")
        if not (0.0 <= self.brightness < 1.0 and 0.0 <= self.contrast < 1.0):
            raise InputError("brightness and contrast must lie in [0, 1)")

    def with_overrides(self, **changes) -> EmbedderPreset:
        """A copy with some fields replaced (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def to_json(self) -> dict:
        """JSON-safe description, stored in the checkpoint."""
        return {
            "name": self.name,
            "model": self.model.to_json(),
            "steps": self.steps,
            "batch_size": self.batch_size,
            "lr": self.lr,
            "weight_decay": self.weight_decay,
            "warmup_steps": self.warmup_steps,
            "jitter": self.jitter,
            "crop_scale": self.crop_scale,
            "brightness": self.brightness,
            "contrast": self.contrast,
            "flip": self.flip,
            "save_every": self.save_every,
            "seed": self.seed,
        }

    @classmethod
    def from_json(cls, data: dict) -> EmbedderPreset:
        """Inverse of :meth:`to_json`."""
        values = dict(data)
        values["model"] = DualEncoderConfig.from_json(values["model"])
        return cls(**values)


PRESETS: dict[str, EmbedderPreset] = {
    "cpu-small": EmbedderPreset(
        name="cpu-small",
        model=DualEncoderConfig(
            embed_dim=128,
            image_size=48,
            image_channels=(32, 64, 128, 256),
            stem_channels=24,
            context_length=64,
            text_width=128,
            text_layers=2,
            text_heads=4,
        ),
        steps=600,
        batch_size=64,
        warmup_steps=50,
        crop_scale=0.85,
        brightness=0.1,
        contrast=0.1,
        flip=True,
        save_every=50,
    ),
    "cpu-base": EmbedderPreset(
        name="cpu-base",
        model=DualEncoderConfig(
            embed_dim=160,
            image_size=64,
            image_channels=(40, 80, 160, 320),
            stem_channels=24,
            context_length=64,
            text_width=160,
            text_layers=3,
            text_heads=4,
        ),
        steps=3000,
        batch_size=128,
        lr=1.5e-3,
        warmup_steps=200,
        jitter=3,
        crop_scale=0.85,
        brightness=0.1,
        contrast=0.1,
        flip=True,
        save_every=250,
    ),
    "gpu-base": EmbedderPreset(
        name="gpu-base",
        model=DualEncoderConfig(
            embed_dim=256,
            image_size=96,
            image_channels=(64, 128, 256, 512),
            stem_channels=32,
            context_length=77,
            text_width=256,
            text_layers=6,
            text_heads=8,
        ),
        steps=20000,
        batch_size=256,
        lr=1e-3,
        warmup_steps=1000,
        jitter=6,
        save_every=1000,
    ),
    "tiny": EmbedderPreset(
        name="tiny",
        model=DualEncoderConfig(
            embed_dim=16,
            image_size=16,
            image_channels=(8, 16),
            stem_channels=8,
            context_length=24,
            text_width=32,
            text_layers=1,
            text_heads=2,
        ),
        steps=6,
        batch_size=8,
        warmup_steps=2,
        jitter=1,
        save_every=3,
    ),
}


def get_preset(name: str) -> EmbedderPreset:
    """The preset called ``name``; an unknown name raises :class:`InputError` listing them."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(
            f"unknown embedder preset {name!r}; choose one of {', '.join(sorted(PRESETS))}"
        ) from None
