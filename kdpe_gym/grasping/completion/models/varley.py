"""Varley et al. 2017 ("Shape completion enabled robotic grasping"): a voxel CNN baseline.

Input: the partial cloud's 40³ occupancy over the unit cube of the normalised frame. Three 3D
convolutions of ``filters`` 4³ kernels with ReLU (max-pooling after the first two), two dense
layers, and a 40³ sigmoid output: the probability that each cell is occupied by the complete
object's surface. The model returns logits; :func:`torch.sigmoid` gives the occupancy.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from kdpe_gym.grasping.completion.clouds import GRID_SIZE


@dataclass(frozen=True)
class VarleyConfig:
    """Sizes of a Varley network (defaults: the paper's 64 filters and 1372-wide dense layer)."""

    grid_size: int = GRID_SIZE
    filters: int = 64
    hidden: int = 1372


class VarleyCompletion(nn.Module):
    """Occupancy (B, 1, G, G, G) → occupancy logits (B, G, G, G)."""

    def __init__(self, config: VarleyConfig) -> None:
        super().__init__()
        self.config = config
        f = config.filters
        self.features = nn.Sequential(
            nn.Conv3d(1, f, 4),
            nn.ReLU(),
            nn.MaxPool3d(2),
            nn.Conv3d(f, f, 4),
            nn.ReLU(),
            nn.MaxPool3d(2),
            nn.Conv3d(f, f, 4),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.features(torch.zeros(1, 1, *(config.grid_size,) * 3)).shape[1]
        self.dense = nn.Sequential(
            nn.Linear(flat, config.hidden), nn.ReLU(), nn.Linear(config.hidden, config.grid_size**3)
        )

    def forward(
        self, occupancy: torch.Tensor, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Logits of the completed occupancy; ``generator`` is unused (deterministic model)."""
        del generator
        size = self.config.grid_size
        return self.dense(self.features(occupancy)).view(-1, size, size, size)
