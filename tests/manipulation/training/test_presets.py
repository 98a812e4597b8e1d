"""Training presets: the thesis settings and the CPU configuration."""

import pytest

from kdpe_gym.manipulation.training.presets import CPU_IMAGE_STEP_SECONDS, PRESETS, get_preset


def test_paper_preset_follows_the_thesis():
    p = get_preset("paper")
    assert (p.steps, p.lr, p.betas, p.weight_decay) == (80_000, 1e-4, (0.95, 0.999), 1e-6)
    assert (p.eval_scheduler, p.eval_inference_steps, p.num_train_timesteps) == ("DDPM", 100, 100)
    assert (p.horizon, p.n_obs_steps, p.n_action_steps) == (16, 2, 8)


def test_cpu_small_is_the_measured_quick_configuration():
    p = get_preset("cpu-small")
    assert p.down_dims == (64, 128, 256) and p.steps == 3000 and p.batch_size == 64
    assert (p.eval_scheduler, p.eval_inference_steps) == ("DDIM", 10)
    assert p.mask_padding and p.min_range > 0


def test_overrides_and_unknown_names():
    assert get_preset("cpu-small").with_overrides(steps=10, seed=None).steps == 10
    assert set(PRESETS) == {"cpu-image", "cpu-small", "paper"}
    with pytest.raises(ValueError, match="choose one of"):
        get_preset("huge")


def test_cpu_image_is_the_compact_encoder_sized_to_60_minutes_here():
    p = get_preset("cpu-image")
    assert (p.image_encoder, p.compact_channels) == ("compact", (32, 32, 32, 32))
    assert (p.image_size, p.crop_size) == (84, 76)
    assert p.batch_size == 64 and p.down_dims == get_preset("cpu-small").down_dims
    assert (p.eval_scheduler, p.eval_inference_steps) == ("DDIM", 10)
    assert 0 < CPU_IMAGE_STEP_SECONDS and p.steps * CPU_IMAGE_STEP_SECONDS <= 60 * 60
    # Low-dimensional presets keep LeRobot's ResNet for images and any camera size.
    for name in ("cpu-small", "paper"):
        assert get_preset(name).image_encoder == "resnet"
        assert get_preset(name).image_size is None and get_preset(name).crop_size is None


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"image_encoder": "vit"}, "image_encoder must be one of"),
        ({"crop_size": 90}, r"crop_size \(90\) must not exceed image_size \(84\)"),
        ({"image_size": 0}, "image_size must be a positive"),
    ],
)
def test_image_fields_are_validated(changes, message):
    with pytest.raises(ValueError, match=message):
        get_preset("cpu-image").with_overrides(**changes)
