"""The three networks: shapes, seeded construction, the hypernetwork's generated layers,
Monte-Carlo dropout from an explicit generator."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.checkpoints import new_model
from kdpe_gym.grasping.completion.models.hyper import HyperCompletion, HyperConfig
from kdpe_gym.grasping.completion.models.usn import seeded_dropout
from kdpe_gym.grasping.completion.presets import get_preset, widened_hyper
from tests.grasping.completion.conftest import TINY_POINTS, tiny_preset


def test_hyper_paper_sizes_generate_about_2_4k_parameters_per_shape() -> None:
    model = HyperCompletion(HyperConfig())
    assert model.layer_dims == (3, 32, 32, 32, 1)
    assert model.generated_parameters() == 3 * 32 + 32 * 32 * 2 + 32 + 2 * (32 * 3 + 1)
    assert 2300 < model.generated_parameters() < 2500
    assert (
        len(model.blocks) == 6 and model.blocks[0].graph_k == 8 and model.blocks[1].graph_k is None
    )


def test_hyper_forward_shapes_and_per_shape_weights() -> None:
    model = new_model(tiny_preset("hyper"))
    partial = torch.rand(3, TINY_POINTS, 3) - 0.5
    queries = torch.rand(3, 50, 3) - 0.5
    logits = model(partial, queries)
    assert logits.shape == (3, 50)
    layers = model.implicit_weights(model.encode(partial))
    assert [w.shape for w, _, _ in layers] == [(3, 32, 3), (3, 32, 32), (3, 32, 32), (3, 1, 32)]
    alone = model(partial[1:2], queries[1:2])
    torch.testing.assert_close(alone, logits[1:2], rtol=1e-5, atol=1e-5)  # batch-independent


def test_seeded_construction_is_reproducible_and_leaves_global_rng_alone() -> None:
    before = torch.random.get_rng_state()
    first, second = new_model(tiny_preset("usn")), new_model(tiny_preset("usn"))
    other = new_model(tiny_preset("usn").with_overrides(seed=12))
    assert torch.equal(torch.random.get_rng_state(), before)
    for (name, a), (_, b), (_, c) in zip(
        first.state_dict().items(),
        second.state_dict().items(),
        other.state_dict().items(),
        strict=True,
    ):
        assert torch.equal(a, b), name
        if a.numel() > 4 and "bias" not in name:
            assert not torch.equal(a, c), name


def test_voxel_models_map_40_cubed_to_40_cubed() -> None:
    grid = torch.zeros(2, 1, 40, 40, 40)
    grid[:, :, 10:20, 10:20, 10:20] = 1
    for method in ("varley", "usn"):
        out = new_model(tiny_preset(method))(grid, generator=torch.Generator().manual_seed(0))
        assert out.shape == (2, 40, 40, 40)


def test_usn_dropout_is_seeded() -> None:
    model = new_model(tiny_preset("usn"))
    grid = (torch.rand(1, 1, 40, 40, 40, generator=torch.Generator().manual_seed(1)) > 0.9).float()

    def run(seed: int) -> torch.Tensor:
        return model(grid, generator=torch.Generator().manual_seed(seed))

    assert torch.equal(run(0), run(0))
    assert not torch.equal(run(0), run(1))
    x = torch.ones(10000)
    dropped = seeded_dropout(x, 0.2, torch.Generator().manual_seed(0))
    assert abs(float((dropped == 0).float().mean()) - 0.2) < 0.02
    assert torch.equal(seeded_dropout(x, 0.0, None), x)


def _first_layer_breakpoints(config: HyperConfig, shapes: int = 64) -> torch.Tensor:
    """Distance from the origin of each first-layer unit's breakpoint plane, per shape."""
    from kdpe_gym.grasping.completion.models.initialisation import build_seeded

    model = build_seeded(lambda: HyperCompletion(config), seed=0)
    feature = torch.randn(
        shapes, config.global_dims[-1], generator=torch.Generator().manual_seed(1)
    )
    weight, scale, bias = model.implicit_weights(feature)[0]
    return ((bias * scale).abs() / (weight * scale.unsqueeze(-1)).norm(dim=-1)).flatten()


def test_bias_spread_moves_the_first_layer_breakpoints_out_from_the_origin() -> None:
    base = tiny_preset("hyper").model
    near = _first_layer_breakpoints(base).median()
    spread = _first_layer_breakpoints(dataclasses.replace(base, bias_spread=0.5)).median()
    assert near < 0.1  # every plane passes near the origin
    assert 0.15 < spread < 0.4  # |u| uniform on [0, 0.5]: median 0.25, widened by |w|'s spread
    with pytest.raises(ValueError, match="bias_spread"):
        dataclasses.replace(base, bias_spread=-1.0)


def test_widened_hyper_scales_the_encoder_and_sets_the_implicit_widths() -> None:
    base = get_preset("hyper", "cpu-small").model
    wide = widened_hyper(base, encoder_width=2.0)
    assert wide.grouper_channels == tuple(2 * c for c in base.grouper_channels)
    assert wide.embed_dim == 2 * base.embed_dim and wide.global_dims == (512, 512)
    assert wide.implicit_dims == base.implicit_dims
    odd = widened_hyper(base, encoder_width=1.3)
    assert odd.embed_dim % odd.num_heads == 0 and all(c % 4 == 0 for c in odd.grouper_channels)
    deep = widened_hyper(tiny_preset("hyper").model, implicit_dims=(64, 64))
    model = HyperCompletion(deep)
    assert model.layer_dims == (3, 64, 64, 1)
    logits = model(torch.rand(2, TINY_POINTS, 3) - 0.5, torch.rand(2, 10, 3) - 0.5)
    assert logits.shape == (2, 10)
    with pytest.raises(InputError, match="width factor must be > 0"):
        widened_hyper(base, encoder_width=0)
