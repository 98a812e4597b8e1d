"""The compact CLIP-style dual encoder: a small CNN image tower and a small causal text transformer.

Both towers end in a linear projection to a shared ``embed_dim`` space; training (see
:mod:`kdpe_gym.retrieval.embedders.training`) aligns matching image/caption pairs there with
CLIP's symmetric contrastive loss and a learned temperature.

- Image tower: a stem convolution, then one stage per entry of ``image_channels``, each a
  stride-2 3×3 convolution followed by a residual 3×3 block (GroupNorm, GELU), global average
  pooling, a linear projection. Inputs are float images in ``[0, 1]`` of size ``image_size``,
  normalised with CLIP's channel mean and std inside the tower.
- Text tower: CLIP's layout — token embeddings over open_clip's 49 408-entry BPE vocabulary plus
  learned positions, pre-norm transformer layers with a causal mask, a final LayerNorm, the
  features at the end-of-text token (the largest id, so ``argmax`` finds it) projected linearly.
  :meth:`TextTower.forward_embeddings` runs it from token embeddings, which is what textual
  inversion needs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


@dataclass(frozen=True)
class DualEncoderConfig:
    """Architecture of a :class:`CompactDualEncoder` (stored in every checkpoint).

    Attributes:
        embed_dim: joint embedding size.
        image_size: side of the square image the image tower sees (inputs are resized to it).
        image_channels: output channels of each image stage (each halves the resolution).
        stem_channels: channels of the stem convolution.
        vocab_size: rows of the token-embedding table (open_clip's BPE vocabulary).
        context_length: tokens per prompt.
        text_width: token-embedding and transformer width.
        text_layers: transformer layers.
        text_heads: attention heads per layer.
    """

    embed_dim: int = 128
    image_size: int = 64
    image_channels: tuple[int, ...] = (32, 64, 128, 256)
    stem_channels: int = 24
    vocab_size: int = 49408
    context_length: int = 32
    text_width: int = 128
    text_layers: int = 3
    text_heads: int = 4

    def __post_init__(self) -> None:
        if self.text_width % self.text_heads:
            raise ValueError(
                f"text_width {self.text_width} is not divisible by text_heads {self.text_heads}"
            )
        if self.image_size < 2 ** len(self.image_channels):
            raise ValueError(
                f"image_size {self.image_size} is too small for {len(self.image_channels)} "
                "stride-2 stages"
            )

    def to_json(self) -> dict:
        """The config as JSON-safe values."""
        return asdict(self) | {"image_channels": list(self.image_channels)}

    @classmethod
    def from_json(cls, data: dict) -> DualEncoderConfig:
        """Inverse of :meth:`to_json`; unknown keys are an error."""
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown dual-encoder config keys: {sorted(unknown)}")
        values = dict(data)
        if "image_channels" in values:
            values["image_channels"] = tuple(int(c) for c in values["image_channels"])
        return cls(**values)


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(num_groups=min(8, channels), num_channels=channels)


class _ResidualBlock(nn.Module):
    def __init__(self, channels: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(channels, channels, 3, padding=1, bias=False),
            _group_norm(channels),
            nn.GELU(),
            nn.Conv2d(channels, channels, 3, padding=1, bias=False),
            _group_norm(channels),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.gelu(x + self.body(x))


class ImageTower(nn.Module):
    """CNN from ``(n, 3, S, S)`` float images in ``[0, 1]`` to ``(n, embed_dim)`` features."""

    def __init__(self, config: DualEncoderConfig) -> None:
        super().__init__()
        self.register_buffer("mean", torch.tensor(CLIP_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(CLIP_STD).view(1, 3, 1, 1), persistent=False)
        layers: list[nn.Module] = [
            nn.Conv2d(3, config.stem_channels, 3, padding=1, bias=False),
            _group_norm(config.stem_channels),
            nn.GELU(),
        ]
        channels = config.stem_channels
        for out_channels in config.image_channels:
            layers += [
                nn.Conv2d(channels, out_channels, 3, stride=2, padding=1, bias=False),
                _group_norm(out_channels),
                nn.GELU(),
                _ResidualBlock(out_channels),
            ]
            channels = out_channels
        self.features = nn.Sequential(*layers)
        self.projection = nn.Linear(channels, config.embed_dim)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = (images - self.mean) / self.std
        x = self.features(x).mean(dim=(2, 3))
        return self.projection(x)


class TextTower(nn.Module):
    """CLIP-layout causal transformer from token ids to ``(n, embed_dim)`` features."""

    def __init__(self, config: DualEncoderConfig) -> None:
        super().__init__()
        self.token_embedding = nn.Embedding(config.vocab_size, config.text_width)
        self.positional_embedding = nn.Parameter(
            torch.empty(config.context_length, config.text_width)
        )
        layer = nn.TransformerEncoderLayer(
            d_model=config.text_width,
            nhead=config.text_heads,
            dim_feedforward=4 * config.text_width,
            dropout=0.0,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.transformer = nn.TransformerEncoder(
            layer, num_layers=config.text_layers, enable_nested_tensor=False
        )
        self.ln_final = nn.LayerNorm(config.text_width)
        self.projection = nn.Linear(config.text_width, config.embed_dim, bias=False)
        causal = torch.full((config.context_length, config.context_length), float("-inf"))
        self.register_buffer("causal_mask", torch.triu(causal, diagonal=1), persistent=False)
        nn.init.normal_(self.token_embedding.weight, std=0.02)
        nn.init.normal_(self.positional_embedding, std=0.01)
        nn.init.normal_(self.projection.weight, std=config.text_width**-0.5)

    def forward(self, token_ids: torch.Tensor) -> torch.Tensor:
        return self.forward_embeddings(token_ids, self.token_embedding(token_ids))

    def forward_embeddings(
        self, token_ids: torch.Tensor, token_embeddings: torch.Tensor
    ) -> torch.Tensor:
        """Features from token embeddings; ``token_ids`` locate the end-of-text token.

        Columns after the last end-of-text token of the batch are padding; under the causal mask
        they cannot change the pooled features, so they are cut before the transformer runs.
        """
        end = token_ids.argmax(dim=1)
        length = int(end.max()) + 1
        token_embeddings = token_embeddings[:, :length]
        x = token_embeddings + self.positional_embedding[:length]
        x = self.transformer(x, mask=self.causal_mask[:length, :length], is_causal=True)
        x = self.ln_final(x)
        pooled = x[torch.arange(x.shape[0], device=x.device), end]
        return self.projection(pooled)


class CompactDualEncoder(nn.Module):
    """The two towers and CLIP's learned temperature (``logit_scale``, log of 1/τ)."""

    def __init__(self, config: DualEncoderConfig) -> None:
        super().__init__()
        self.config = config
        self.image = ImageTower(config)
        self.text = TextTower(config)
        self.logit_scale = nn.Parameter(torch.tensor(math.log(1 / 0.07)))

    def encode_images(self, images: torch.Tensor) -> torch.Tensor:
        """L2-normalised image embeddings of ``(n, 3, S, S)`` float images in ``[0, 1]``."""
        return F.normalize(self.image(images), dim=-1)

    def encode_token_ids(self, token_ids: torch.Tensor) -> torch.Tensor:
        """L2-normalised text embeddings of ``(n, context_length)`` token ids."""
        return F.normalize(self.text(token_ids), dim=-1)


def parameter_count(module: nn.Module) -> int:
    """Number of scalar parameters of ``module``."""
    return sum(p.numel() for p in module.parameters())
