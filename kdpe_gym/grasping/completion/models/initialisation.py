"""Seeded weight initialisation, so a model is a function of (config, seed) alone.

``torch.nn`` layers draw their initial weights from torch's global generator when they are
built. :func:`build_seeded` builds a model inside ``torch.random.fork_rng`` (the caller's stream
is restored afterwards) and then re-draws every parameter from a ``torch.Generator`` seeded with
``seed``, with PyTorch's own default schemes (uniform ±1/√fan_in for linear and convolution
layers, Xavier for attention projections, ones/zeros for norms).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar

import torch
from torch import nn

ModuleT = TypeVar("ModuleT", bound=nn.Module)


def _fan_in(weight: torch.Tensor) -> int:
    return int(weight.shape[1] * math.prod(weight.shape[2:])) if weight.dim() > 1 else 1


def reset_parameters(module: nn.Module, generator: torch.Generator) -> None:
    """Re-draw every parameter of ``module`` from ``generator`` (PyTorch's default schemes)."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear | nn.Conv1d | nn.Conv2d | nn.Conv3d | nn.ConvTranspose3d):
            weight = layer.weight
            fan = (
                _fan_in(weight)
                if not isinstance(layer, nn.ConvTranspose3d)
                else (int(weight.shape[0] * math.prod(weight.shape[2:])))
            )
            bound = 1 / math.sqrt(fan)
            with torch.no_grad():
                weight.uniform_(-bound, bound, generator=generator)
                if layer.bias is not None:
                    layer.bias.uniform_(-bound, bound, generator=generator)
        elif isinstance(layer, nn.MultiheadAttention):
            with torch.no_grad():
                if layer.in_proj_weight is not None:
                    nn.init.xavier_uniform_(layer.in_proj_weight, generator=generator)
                out = layer.out_proj.weight
                bound = 1 / math.sqrt(out.shape[1])
                out.uniform_(-bound, bound, generator=generator)
                for bias in (layer.in_proj_bias, layer.out_proj.bias):
                    if bias is not None:
                        bias.zero_()
        elif isinstance(layer, nn.LayerNorm | nn.GroupNorm | nn.BatchNorm1d):
            with torch.no_grad():
                if layer.weight is not None:
                    layer.weight.fill_(1.0)
                if layer.bias is not None:
                    layer.bias.zero_()


def build_seeded(factory: Callable[[], ModuleT], seed: int) -> ModuleT:
    """``factory()`` with every parameter drawn from a generator seeded with ``seed``.

    A model that needs a special initialisation defines ``initialise(generator)``; it is called
    after the defaults.
    """
    with torch.random.fork_rng(devices=[]):
        model = factory()
    generator = torch.Generator().manual_seed(int(seed))
    reset_parameters(model, generator)
    special = getattr(model, "initialise", None)
    if callable(special):
        special(generator)
    return model
