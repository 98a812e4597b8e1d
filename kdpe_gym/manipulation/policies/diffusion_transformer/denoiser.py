"""A transformer that predicts the noise (or the clean sample) of an action trajectory.

The design follows the time-series diffusion transformer of Diffusion Policy (Chi et al. 2023,
§III-B, "TransformerForDiffusion"): every action step of the noisy trajectory is one token of a
transformer *decoder*; the diffusion timestep (a sinusoidal embedding) and one token per
observation step form the *memory* the decoder cross-attends to. Two masks make it causal in
time when ``causal=True``:

- self-attention: action token ``t`` attends to action tokens ``0..t`` only;
- cross-attention: action token ``t`` attends to the timestep token and to observation tokens
  ``0..t`` (observation step ``k`` is aligned with horizon index ``k``, as in LeRobot's windows:
  the horizon starts at the first observation). Every action token sees the timestep.

With ``causal=False`` every token attends to every token. The call signature is the one of
LeRobot's ``DiffusionConditionalUnet1d`` so the module drops into ``DiffusionModel.unet``:
``forward(sample (B, H, D), timestep (B,), global_cond (B, n_obs_steps·C)) -> (B, H, D)``, where
``global_cond`` is LeRobot's flattened per-step conditioning (``(B, n_obs_steps, C)`` flattened),
which this module cuts back into ``n_obs_steps`` tokens.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


class SinusoidalTimestepEmbedding(nn.Module):
    """Transformer-style sin/cos features of a (B,) diffusion timestep, ``dim`` wide (even)."""

    def __init__(self, dim: int, max_period: float = 10_000.0) -> None:
        super().__init__()
        if dim < 2 or dim % 2:
            raise ValueError(f"the timestep embedding width must be even and >= 2, got {dim}")
        half = dim // 2
        exponent = torch.arange(half, dtype=torch.float32) / max(half - 1, 1)
        self.register_buffer(
            "frequencies", torch.exp(-math.log(max_period) * exponent), persistent=False
        )

    def forward(self, timestep: Tensor) -> Tensor:
        """(B, dim) embedding of (B,) integer or real timesteps."""
        angles = timestep.to(self.frequencies.dtype)[:, None] * self.frequencies[None, :]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


def causal_masks(horizon: int, n_obs_steps: int) -> tuple[Tensor, Tensor]:
    """Boolean ``(self_mask (H, H), memory_mask (H, 1 + n_obs_steps))``; True = blocked.

    Memory column 0 is the timestep token (never blocked), column ``1 + k`` observation step
    ``k`` (visible from action token ``t`` when ``k <= t``).
    """
    steps = torch.arange(horizon)
    self_mask = steps[None, :] > steps[:, None]
    obs = torch.arange(n_obs_steps)
    memory_mask = torch.zeros(horizon, 1 + n_obs_steps, dtype=torch.bool)
    memory_mask[:, 1:] = obs[None, :] > steps[:, None]
    return self_mask, memory_mask


class TransformerDenoiser(nn.Module):
    """Action-token transformer decoder conditioned on the timestep and the observation steps.

    Args:
        action_dim: D, the width of one action.
        horizon: H, tokens per trajectory (learned positional embedding of that length).
        n_obs_steps: observation tokens; ``global_cond`` must be ``n_obs_steps * cond_dim`` wide.
        cond_dim: width of one observation step's features.
        n_layer: decoder layers.
        n_head: attention heads (must divide ``n_emb``).
        n_emb: token width.
        p_drop_emb: dropout on the input and memory embeddings.
        p_drop_attn: dropout inside the decoder layers (attention and feed-forward).
        causal: apply the temporal masks described in the module docstring.
    """

    def __init__(
        self,
        action_dim: int,
        horizon: int,
        n_obs_steps: int,
        cond_dim: int,
        n_layer: int = 8,
        n_head: int = 4,
        n_emb: int = 256,
        p_drop_emb: float = 0.0,
        p_drop_attn: float = 0.3,
        causal: bool = True,
    ) -> None:
        super().__init__()
        for name, value in (
            ("action_dim", action_dim),
            ("horizon", horizon),
            ("n_obs_steps", n_obs_steps),
            ("cond_dim", cond_dim),
            ("n_layer", n_layer),
            ("n_head", n_head),
        ):
            if value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value}")
        if n_emb % n_head or n_emb % 2:
            raise ValueError(f"n_emb ({n_emb}) must be even and divisible by n_head ({n_head})")
        self.action_dim, self.horizon = action_dim, horizon
        self.n_obs_steps, self.cond_dim = n_obs_steps, cond_dim
        self.causal = causal

        self.action_embed = nn.Linear(action_dim, n_emb)
        self.action_position = nn.Parameter(torch.zeros(1, horizon, n_emb))
        self.timestep_embed = SinusoidalTimestepEmbedding(n_emb)
        self.observation_embed = nn.Linear(cond_dim, n_emb)
        self.memory_position = nn.Parameter(torch.zeros(1, 1 + n_obs_steps, n_emb))
        self.embed_dropout = nn.Dropout(p_drop_emb)
        self.memory_mlp = nn.Sequential(
            nn.Linear(n_emb, 4 * n_emb), nn.Mish(), nn.Linear(4 * n_emb, n_emb)
        )
        layer = nn.TransformerDecoderLayer(
            d_model=n_emb,
            nhead=n_head,
            dim_feedforward=4 * n_emb,
            dropout=p_drop_attn,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.decoder = nn.TransformerDecoder(layer, num_layers=n_layer)
        self.final_norm = nn.LayerNorm(n_emb)
        self.head = nn.Linear(n_emb, action_dim)
        self_mask, memory_mask = causal_masks(horizon, n_obs_steps)
        self.register_buffer("self_mask", self_mask, persistent=False)
        self.register_buffer("memory_mask", memory_mask, persistent=False)
        self._init_weights()

    def _init_weights(self) -> None:
        """Small normal weights (std 0.02), zero biases, unit LayerNorms (GPT-style)."""
        for module in self.modules():
            if isinstance(module, nn.Linear):
                nn.init.normal_(module.weight, std=0.02)
                if module.bias is not None:
                    nn.init.zeros_(module.bias)
            elif isinstance(module, nn.MultiheadAttention):
                nn.init.normal_(module.in_proj_weight, std=0.02)
                nn.init.zeros_(module.in_proj_bias)
            elif isinstance(module, nn.LayerNorm):
                nn.init.ones_(module.weight)
                nn.init.zeros_(module.bias)
        nn.init.normal_(self.action_position, std=0.02)
        nn.init.normal_(self.memory_position, std=0.02)

    def forward(self, sample: Tensor, timestep: Tensor | int, global_cond: Tensor) -> Tensor:
        """(B, H, D) prediction for a (B, H, D) noisy ``sample`` at diffusion ``timestep``.

        ``timestep`` is an int, a 0-d tensor or a (B,) tensor; ``global_cond`` is
        (B, n_obs_steps · cond_dim).
        """
        if sample.ndim != 3 or tuple(sample.shape[1:]) != (self.horizon, self.action_dim):
            raise ValueError(
                f"sample must have shape (B, {self.horizon}, {self.action_dim}), got "
                f"{tuple(sample.shape)}"
            )
        b = sample.shape[0]
        expected = self.n_obs_steps * self.cond_dim
        if global_cond is None or tuple(global_cond.shape) != (b, expected):
            got = None if global_cond is None else tuple(global_cond.shape)
            raise ValueError(
                f"global_cond must have shape ({b}, {expected}) ({self.n_obs_steps} observation "
                f"steps × {self.cond_dim} features), got {got}"
            )
        timestep = torch.as_tensor(timestep, device=sample.device)
        if timestep.ndim == 0:
            timestep = timestep.expand(b)
        time_token = self.timestep_embed(timestep).to(sample.dtype)[:, None, :]
        obs_tokens = self.observation_embed(global_cond.reshape(b, self.n_obs_steps, -1))
        memory = torch.cat([time_token, obs_tokens], dim=1) + self.memory_position
        memory = self.memory_mlp(self.embed_dropout(memory))
        tokens = self.embed_dropout(self.action_embed(sample) + self.action_position)
        tokens = self.decoder(
            tgt=tokens,
            memory=memory,
            tgt_mask=self.self_mask if self.causal else None,
            memory_mask=self.memory_mask if self.causal else None,
        )
        return self.head(self.final_norm(tokens))
