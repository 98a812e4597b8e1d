"""USN (Lundell et al. 2019, "Robust grasp planning over uncertain shape completions").

A 3D convolutional encoder-decoder over the 40³ occupancy of the partial cloud: encoder
1 → 64 → 128 → 256 channels (4³ kernels, stride 2), a fully connected bottleneck of 2000 units,
decoder of transposed convolutions back to 40³. Dropout (p = 0.2) on the bottleneck is kept at
test time: averaging ``samples`` Monte-Carlo passes gives the completion, their spread its
uncertainty. Dropout masks are drawn from an explicit ``torch.Generator`` (never torch's global
stream), so a seeded completion is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from kdpe_gym.grasping.completion.clouds import GRID_SIZE


@dataclass(frozen=True)
class USNConfig:
    """Sizes of a USN network (defaults: Lundell et al.'s channels and 2000-unit bottleneck)."""

    grid_size: int = GRID_SIZE
    channels: tuple[int, int, int] = (64, 128, 256)
    bottleneck: int = 2000
    dropout: float = 0.2
    samples: int = 10


def seeded_dropout(x: torch.Tensor, p: float, generator: torch.Generator | None) -> torch.Tensor:
    """Inverted dropout with masks from ``generator`` (identity when ``p == 0``)."""
    if p == 0:
        return x
    if generator is None:
        raise ValueError("Monte-Carlo dropout needs a torch.Generator for its masks")
    # Masks are drawn on the CPU generator (the same masks on every device), then moved.
    keep = (torch.rand(x.shape, generator=generator) >= p).to(x.device)
    return x * keep / (1 - p)


class USNCompletion(nn.Module):
    """Occupancy (B, 1, G, G, G) → occupancy logits (B, G, G, G) under one dropout mask."""

    def __init__(self, config: USNConfig) -> None:
        super().__init__()
        self.config = config
        c1, c2, c3 = config.channels
        self.encoder = nn.Sequential(
            nn.Conv3d(1, c1, 4, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv3d(c1, c2, 4, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv3d(c2, c3, 4, stride=2, padding=1),
            nn.ReLU(),
        )
        with torch.no_grad():
            encoded = self.encoder(torch.zeros(1, 1, *(config.grid_size,) * 3)).shape[1:]
        self.encoded_shape = tuple(int(s) for s in encoded)
        flat = int(torch.tensor(self.encoded_shape).prod())
        self.squeeze = nn.Linear(flat, config.bottleneck)
        self.expand = nn.Linear(config.bottleneck, flat)
        self.decoder = nn.Sequential(
            nn.ConvTranspose3d(c3, c2, 4, stride=2, padding=1),
            nn.ReLU(),
            nn.ConvTranspose3d(c2, c1, 4, stride=2, padding=1),
            nn.ReLU(),
            nn.ConvTranspose3d(c1, 1, 4, stride=2, padding=1),
        )

    def forward(
        self, occupancy: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Logits of one Monte-Carlo sample of the completion (dropout masks from ``generator``)."""
        size = self.config.grid_size
        p = self.config.dropout
        code = self.encoder(occupancy).flatten(1)
        code = seeded_dropout(torch.relu(self.squeeze(code)), p, generator)
        code = seeded_dropout(torch.relu(self.expand(code)), p, generator)
        decoded = self.decoder(code.view(-1, *self.encoded_shape))
        if decoded.shape[-1] != size:  # grid sizes that are not a multiple of 8
            decoded = nn.functional.interpolate(decoded, size=(size,) * 3, mode="trilinear")
        return decoded.view(-1, size, size, size)
