"""Camera encoders of the kdpe-gym policy types: the compact CNN builds, saves, reloads and
crops like LeRobot's encoder; the default (ResNet) keeps LeRobot's model bit for bit."""

from __future__ import annotations

import json

import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy, DiffusionRgbEncoder

from kdpe_gym.manipulation.policies.diffusion_min_range import DiffusionMinRangeConfig
from kdpe_gym.manipulation.policies.diffusion_min_range.modeling_diffusion_min_range import (
    DiffusionMinRangePolicy,
)
from kdpe_gym.manipulation.policies.diffusion_transformer import DiffusionTransformerConfig
from kdpe_gym.manipulation.policies.diffusion_transformer.modeling_diffusion_transformer import (
    DiffusionTransformerPolicy,
)
from kdpe_gym.manipulation.policies.image_encoders import CompactRgbEncoder, compact_backbone

CAMERAS = ("observation.images.agentview", "observation.images.robot0_eye_in_hand")


def _config(config_class=DiffusionMinRangeConfig, size: int = 32, **changes):
    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (9,))}
    inputs |= {key: PolicyFeature(FeatureType.VISUAL, (3, size, size)) for key in CAMERAS}
    values = dict(
        input_features=inputs,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (10,))},
        down_dims=(16, 32),
        horizon=16,
        n_obs_steps=2,
        n_action_steps=8,
        crop_shape=(size - 4, size - 4),
        use_group_norm=True,
        device="cpu",
        push_to_hub=False,
    )
    return config_class(**{**values, **changes})


def _seeded(policy_class, config, seed: int = 0):
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return policy_class(config).eval()


def _batch(size: int = 32, seed: int = 1) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    batch = {"observation.state": torch.randn(2, 2, 9, generator=g)}
    images = torch.rand(2, 2, len(CAMERAS), 3, size, size, generator=g)
    return batch | {"observation.images": images}


def _actions(policy, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """Denoised actions from fixed initial noise (DDPM draws its step noise from the global
    generator, seeded here too)."""
    noise = torch.randn(2, 16, 10, generator=torch.Generator().manual_seed(2))
    with torch.no_grad(), torch.random.fork_rng(devices=[]):
        torch.manual_seed(3)
        return policy.diffusion.generate_actions(batch, noise=noise)


def test_compact_encoder_is_small_and_feeds_spatial_softmax_keypoints():
    policy = _seeded(DiffusionMinRangePolicy, _config(image_encoder="compact"))
    encoders = policy.diffusion.rgb_encoder
    assert len(encoders) == 2 and all(isinstance(e, CompactRgbEncoder) for e in encoders)
    # 28x28 crop -> stride 2 -> 14 -> stride 2 -> 7; 32 keypoints as (x, y): 64 features.
    assert encoders[0].pool._in_h == encoders[0].pool._in_w == 7
    assert encoders[0].feature_dim == 64
    n_compact = sum(p.numel() for p in encoders.parameters())
    resnet = _seeded(DiffusionMinRangePolicy, _config()).diffusion.rgb_encoder
    assert n_compact < sum(p.numel() for p in resnet.parameters()) / 100
    features = encoders[0](torch.rand(5, 3, 32, 32))
    assert features.shape == (5, 64) and torch.isfinite(features).all()


def test_compact_backbone_layers_and_norms():
    net = compact_backbone((32, 32, 48), group_norm=True)
    convs = [m for m in net if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels) for c in convs] == [(3, 32), (32, 32), (32, 48)]
    strides = [(c.kernel_size, c.stride) for c in convs]
    assert strides == [((5, 5), (2, 2)), ((3, 3), (2, 2)), ((3, 3), (1, 1))]
    assert [m.num_groups for m in net if isinstance(m, torch.nn.GroupNorm)] == [2, 2, 3]
    assert net(torch.zeros(1, 3, 76, 76)).shape == (1, 48, 19, 19)
    batch_norm = compact_backbone((16,), group_norm=False)
    assert isinstance(batch_norm[1], torch.nn.BatchNorm2d)


def test_compact_encoder_crops_like_lerobots_encoder():
    encoder = _seeded(DiffusionMinRangePolicy, _config(image_encoder="compact")).diffusion
    encoder = encoder.rgb_encoder[0]
    assert encoder.forward.__func__ is DiffusionRgbEncoder.forward  # LeRobot's forward
    image = torch.rand(3, 3, 32, 32)
    with torch.no_grad():
        centre = encoder(image)
        torch.testing.assert_close(encoder(image[:, :, 2:30, 2:30]), centre)  # eval: centre crop
        encoder.train()
        torch.manual_seed(0)
        crops = [encoder(image) for _ in range(4)]
    assert any(not torch.allclose(c, crops[0]) for c in crops[1:])  # training: random crops


@pytest.mark.parametrize("config_class", [DiffusionMinRangeConfig, DiffusionTransformerConfig])
def test_config_refuses_unbuildable_encoders(config_class):
    extra = {} if config_class is DiffusionMinRangeConfig else {"n_layer": 1, "n_emb": 16}
    with pytest.raises(ValueError, match="image_encoder must be one of"):
        _config(config_class, image_encoder="vit", **extra)
    with pytest.raises(ValueError, match="multiples of 16"):
        _config(config_class, image_encoder="compact", compact_channels=(24, 32), **extra)
    with pytest.raises(ValueError, match="positive integers"):
        _config(config_class, image_encoder="compact", compact_channels=(), **extra)
    with pytest.raises(ValueError, match="no pretrained weights"):
        _config(
            config_class,
            image_encoder="compact",
            pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1",
            **extra,
        )


def test_compact_policy_saves_and_reloads_with_identical_outputs(tmp_path):
    policy = _seeded(DiffusionMinRangePolicy, _config(image_encoder="compact"))
    policy.save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["type"] == "diffusion_min_range"
    assert (saved["image_encoder"], saved["compact_channels"]) == ("compact", [32, 32, 32, 32])
    loaded = DiffusionMinRangePolicy.from_pretrained(str(tmp_path)).eval()
    assert isinstance(loaded.diffusion.rgb_encoder[0], CompactRgbEncoder)
    assert loaded.state_dict().keys() == policy.state_dict().keys()
    for key, value in policy.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key
    batch = _batch()
    assert torch.equal(_actions(policy, batch), _actions(loaded, batch))


def test_transformer_policy_takes_the_compact_encoder_too(tmp_path):
    config = _config(DiffusionTransformerConfig, image_encoder="compact", n_layer=1, n_emb=16)
    policy = _seeded(DiffusionTransformerPolicy, config)
    assert isinstance(policy.diffusion.rgb_encoder[0], CompactRgbEncoder)
    assert policy.diffusion.unet.cond_dim == 9 + 2 * 64
    policy.save_pretrained(tmp_path)
    loaded = DiffusionTransformerPolicy.from_pretrained(str(tmp_path)).eval()
    batch = _batch()
    assert torch.equal(_actions(policy, batch), _actions(loaded, batch))


@pytest.mark.parametrize("cameras", [True, False], ids=["resnet-images", "low-dim"])
def test_default_encoder_is_lerobots_model_bit_for_bit(cameras):
    """Checkpoints trained before the encoder option keep their weights and their outputs."""
    config = _config()
    if not cameras:
        config = _config(
            input_features={
                "observation.state": PolicyFeature(FeatureType.STATE, (9,)),
                "observation.environment_state": PolicyFeature(FeatureType.ENV, (10,)),
            },
            crop_shape=None,
        )
    ours = _seeded(DiffusionMinRangePolicy, config)
    lerobot = _seeded(DiffusionPolicy, config)
    assert ours.state_dict().keys() == lerobot.state_dict().keys()
    for key, value in lerobot.state_dict().items():
        assert torch.equal(value, ours.state_dict()[key]), key
    if cameras:
        assert type(ours.diffusion.rgb_encoder[0]) is DiffusionRgbEncoder
        batch = _batch()
        assert torch.equal(_actions(ours, batch), _actions(lerobot, batch))


def test_policy_refuses_a_config_of_another_type():
    with pytest.raises(TypeError, match="needs a DiffusionMinRangeConfig"):
        DiffusionMinRangePolicy(_config(DiffusionTransformerConfig, n_layer=1, n_emb=16))
