"""Training presets: the thesis settings and the CPU configuration."""

import pytest

from kdpe_gym.training.presets import PRESETS, get_preset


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
    assert set(PRESETS) == {"cpu-small", "paper"}
    with pytest.raises(ValueError, match="choose one of"):
        get_preset("huge")
