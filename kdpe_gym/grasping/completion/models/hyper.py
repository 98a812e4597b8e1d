"""HyperCompletion: a PoinTr-style encoder and a hypernetwork that writes an implicit surface.

The thesis' method (ch. 2 and 6, after the HyperPCR reference implementation):

1. **DGCNN grouper**: EdgeConv layers over kNN graphs (k = 16) with farthest-point sampling of
   the partial cloud, 2048 → 512 → 128 point proxies, each with a 128-d local feature.
2. **Transformer encoder** over the proxies: tokens = feature projection + positional
   embedding of the proxy centre (3 → 128 → 384), 6 pre-norm blocks (6 heads, MLP ratio 2,
   GELU, no qkv bias); the first block also aggregates a kNN graph feature of the tokens
   (k = 8, LeakyReLU 0.2) and merges it with the attention output.
3. **Global feature**: 384 → 1024 → 1024 per token, max-pool over tokens, LayerNorm(1024).
4. **Hypernetwork**: for each layer of the implicit network, three linear heads of the global
   feature give the layer's weights W, a per-unit scale s and a bias b.
5. **Implicit network** g: 3 → 32 → 32 → 32 → 1, ``x ← LeakyReLU_0.2((W x) · s + b)`` with a
   sigmoid on the last output: g(p) ∈ [0, 1] is the confidence that p lies on the surface.

Differences from the reference, on purpose: the batch norms of the reference's embeddings are
replaced with batch-independent layers (GroupNorm/GELU), so a shape's completion does not
depend on the other shapes of its batch, and every farthest-point sampling starts at index 0
(deterministic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from kdpe_gym.grasping.completion.clouds import (
    gather_points,
    knn_indices,
    torch_farthest_point_indices,
)


@dataclass(frozen=True)
class HyperConfig:
    """Sizes of a HyperCompletion model (defaults: the reference implementation, ``paper``).

    Attributes:
        num_points: points of the partial input cloud.
        grouper_k: neighbours of the grouper's EdgeConv graphs.
        proxy_counts: the two farthest-point sampling sizes of the grouper.
        grouper_channels: output widths of the grouper's four EdgeConv layers (the last is the
            proxies' feature width).
        embed_dim, depth, num_heads, mlp_ratio: the transformer.
        graph_k: neighbours of the first block's graph feature.
        global_dims: widths of the per-token head before the max-pool (the last is the global
            feature's size).
        implicit_dims: hidden widths of the implicit network (input 3, output 1).
        bias_spread: where the implicit network's first-layer units start to bend: their
            generated biases start at ``-sqrt(2) * u`` with ``u`` uniform in
            ``[-bias_spread, bias_spread]`` per unit (``sqrt(2)``: the expected norm of a
            He-initialised first-layer weight row), so each unit's breakpoint plane lies about
            ``|u|`` from the origin. ``0`` (the default): biases start at 0 and every plane
            passes near the origin, while the shapes' surfaces lie 0.2–0.5 out.
    """

    num_points: int = 2048
    grouper_k: int = 16
    proxy_counts: tuple[int, int] = (512, 128)
    grouper_channels: tuple[int, int, int, int] = (32, 64, 64, 128)
    embed_dim: int = 384
    depth: int = 6
    num_heads: int = 6
    mlp_ratio: float = 2.0
    graph_k: int = 8
    global_dims: tuple[int, int] = (1024, 1024)
    implicit_dims: tuple[int, ...] = (32, 32, 32)
    bias_spread: float = 0.0

    def __post_init__(self) -> None:
        if self.bias_spread < 0:
            raise ValueError(f"bias_spread must be >= 0, got {self.bias_spread}")
        if self.embed_dim % self.num_heads:
            raise ValueError(f"embed_dim {self.embed_dim} is not divisible by {self.num_heads}")
        if not self.num_points >= self.proxy_counts[0] >= self.proxy_counts[1] > self.graph_k:
            raise ValueError(f"proxy counts {self.proxy_counts} must shrink from {self.num_points}")


def _edge_features(
    query_xyz: torch.Tensor,
    query_f: torch.Tensor,
    key_xyz: torch.Tensor,
    key_f: torch.Tensor,
    k: int,
) -> torch.Tensor:
    """EdgeConv input (B, 2C, M, k): [f_j - f_i, f_i] over the k nearest keys j of each query i."""
    neighbours = knn_indices(query_xyz, key_xyz, k)  # (B, M, k)
    neighbour_f = gather_points(key_f.transpose(1, 2), neighbours)  # (B, M, k, C)
    centre = query_f.transpose(1, 2).unsqueeze(2).expand_as(neighbour_f)
    return torch.cat([neighbour_f - centre, centre], dim=-1).permute(0, 3, 1, 2)


def _edge_conv(in_channels: int, out_channels: int) -> nn.Sequential:
    groups = 4 if out_channels % 4 == 0 else 1
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, 1, bias=False),
        nn.GroupNorm(groups, out_channels),
        nn.LeakyReLU(0.2),
    )


class DGCNNGrouper(nn.Module):
    """Partial cloud (B, N, 3) → proxy centres (B, P, 3) and their features (B, C, P)."""

    def __init__(self, config: HyperConfig) -> None:
        super().__init__()
        c1, c2, c3, c4 = config.grouper_channels
        self.k = config.grouper_k
        self.proxy_counts = config.proxy_counts
        self.lift = nn.Conv1d(3, 8, 1)
        self.layer1 = _edge_conv(16, c1)
        self.layer2 = _edge_conv(2 * c1, c2)
        self.layer3 = _edge_conv(2 * c2, c3)
        self.layer4 = _edge_conv(2 * c3, c4)

    def _downsample(self, xyz: torch.Tensor, features: torch.Tensor, count: int):
        indices = torch_farthest_point_indices(xyz, count)
        return gather_points(xyz, indices), gather_points(
            features.transpose(1, 2), indices
        ).transpose(1, 2)

    def forward(self, xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Proxies of ``xyz`` (B, N, 3)."""
        features = self.lift(xyz.transpose(1, 2))
        features = self.layer1(_edge_features(xyz, features, xyz, features, self.k)).amax(-1)
        q_xyz, q_f = self._downsample(xyz, features, self.proxy_counts[0])
        features = self.layer2(_edge_features(q_xyz, q_f, xyz, features, self.k)).amax(-1)
        xyz = q_xyz
        features = self.layer3(_edge_features(xyz, features, xyz, features, self.k)).amax(-1)
        q_xyz, q_f = self._downsample(xyz, features, self.proxy_counts[1])
        features = self.layer4(_edge_features(q_xyz, q_f, xyz, features, self.k)).amax(-1)
        return q_xyz, features


class EncoderBlock(nn.Module):
    """Pre-norm transformer block; with ``graph_k`` it also merges a kNN graph feature."""

    def __init__(self, dim: int, heads: int, mlp_ratio: float, graph_k: int | None) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attention = nn.MultiheadAttention(dim, heads, bias=False, batch_first=True)
        self.graph_k = graph_k
        if graph_k is not None:
            self.graph_map = nn.Sequential(nn.Linear(2 * dim, dim), nn.LeakyReLU(0.2))
            self.merge = nn.Linear(2 * dim, dim)
        self.norm2 = nn.LayerNorm(dim)
        hidden = int(dim * mlp_ratio)
        self.mlp = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim))

    def forward(self, tokens: torch.Tensor, xyz: torch.Tensor) -> torch.Tensor:
        """Tokens (B, P, D) at proxy centres ``xyz`` (B, P, 3) → tokens (B, P, D)."""
        normed = self.norm1(tokens)
        attended, _ = self.attention(normed, normed, normed, need_weights=False)
        if self.graph_k is not None:
            neighbours = knn_indices(xyz, xyz, self.graph_k)
            neighbour_f = gather_points(normed, neighbours)  # (B, P, k, D)
            centre = normed.unsqueeze(2).expand_as(neighbour_f)
            graph = self.graph_map(torch.cat([neighbour_f - centre, centre], -1)).amax(2)
            attended = self.merge(torch.cat([attended, graph], -1))
        tokens = tokens + attended
        return tokens + self.mlp(self.norm2(tokens))


class HyperCompletion(nn.Module):
    """Partial cloud → the per-shape weights of an implicit surface-confidence network.

    ``encode(partial)`` gives the global feature, ``implicit_weights(feature)`` the generated
    layers, ``logits(layers, queries)`` the implicit network's pre-sigmoid output; ``forward``
    chains them. Points are in the normalised frame.
    """

    def __init__(self, config: HyperConfig) -> None:
        super().__init__()
        self.config = config
        dim = config.embed_dim
        self.grouper = DGCNNGrouper(config)
        feature_width = config.grouper_channels[-1]
        self.pos_embed = nn.Sequential(nn.Linear(3, 128), nn.GELU(), nn.Linear(128, dim))
        self.input_proj = nn.Sequential(
            nn.Linear(feature_width, dim), nn.GELU(), nn.Linear(dim, dim)
        )
        self.blocks = nn.ModuleList(
            EncoderBlock(
                dim, config.num_heads, config.mlp_ratio, config.graph_k if i == 0 else None
            )
            for i in range(config.depth)
        )
        first, second = config.global_dims
        self.global_head = nn.Sequential(
            nn.Linear(dim, first), nn.LeakyReLU(0.2), nn.Linear(first, second)
        )
        self.global_norm = nn.LayerNorm(second)
        self.layer_dims = (3, *config.implicit_dims, 1)
        self.weight_heads = nn.ModuleList()
        self.scale_heads = nn.ModuleList()
        self.bias_heads = nn.ModuleList()
        for fan_in, fan_out in zip(self.layer_dims[:-1], self.layer_dims[1:], strict=True):
            self.weight_heads.append(nn.Linear(second, fan_in * fan_out))
            self.scale_heads.append(nn.Linear(second, fan_out))
            self.bias_heads.append(nn.Linear(second, fan_out))

    def initialise(self, generator: torch.Generator) -> None:
        """Hypernetwork heads that start as a He-initialised implicit network: generated weights
        of variance 2/fan_in around a unit-variance feature, scales around 1, biases around 0
        (the first layer's spread by :attr:`HyperConfig.bias_spread`)."""
        width = self.config.global_dims[-1]
        with torch.no_grad():
            for layer, (fan_in, w_head, s_head, b_head) in enumerate(
                zip(
                    self.layer_dims[:-1],
                    self.weight_heads,
                    self.scale_heads,
                    self.bias_heads,
                    strict=True,
                )
            ):
                w_head.weight.normal_(0.0, math.sqrt(2.0 / fan_in / width), generator=generator)
                w_head.bias.zero_()
                s_head.weight.normal_(0.0, 0.1 / math.sqrt(width), generator=generator)
                s_head.bias.fill_(1.0)
                b_head.weight.normal_(0.0, 0.1 / math.sqrt(width), generator=generator)
                b_head.bias.zero_()
                if layer == 0 and self.config.bias_spread > 0:
                    spread = math.sqrt(2.0) * self.config.bias_spread
                    b_head.bias.uniform_(-spread, spread, generator=generator)

    def encode(self, partial: torch.Tensor) -> torch.Tensor:
        """Global feature (B, G) of partial clouds (B, N, 3)."""
        xyz, features = self.grouper(partial)
        pos = self.pos_embed(xyz)
        tokens = self.input_proj(features.transpose(1, 2))
        for block in self.blocks:
            tokens = block(tokens + pos, xyz)
        return self.global_norm(self.global_head(tokens).amax(dim=1))

    def implicit_weights(self, feature: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
        """Per-shape layers [(W (B, out, in), s (B, out), b (B, out)), …] from features (B, G)."""
        layers = []
        for fan_in, fan_out, w_head, s_head, b_head in zip(
            self.layer_dims[:-1],
            self.layer_dims[1:],
            self.weight_heads,
            self.scale_heads,
            self.bias_heads,
            strict=True,
        ):
            weight = w_head(feature).view(-1, fan_out, fan_in)
            layers.append((weight, s_head(feature), b_head(feature)))
        return layers

    @staticmethod
    def logits(layers: list[tuple[torch.Tensor, ...]], queries: torch.Tensor) -> torch.Tensor:
        """Implicit-network logits (B, Q) at queries (B, Q, 3); sigmoid gives the confidence."""
        x = queries
        for index, (weight, scale, bias) in enumerate(layers):
            x = torch.bmm(x, weight.transpose(1, 2)) * scale.unsqueeze(1) + bias.unsqueeze(1)
            if index < len(layers) - 1:
                x = nn.functional.leaky_relu(x, 0.2)
        return x.squeeze(-1)

    def forward(self, partial: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """Logits (B, Q) of the surface confidence at ``queries`` (B, Q, 3) given ``partial``."""
        return self.logits(self.implicit_weights(self.encode(partial)), queries)

    def generated_parameters(self) -> int:
        """Parameters the hypernetwork writes per shape (≈ 2.4k for the reference sizes)."""
        return sum(
            i * o + 2 * o for i, o in zip(self.layer_dims[:-1], self.layer_dims[1:], strict=True)
        )
