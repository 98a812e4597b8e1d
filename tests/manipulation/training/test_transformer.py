"""The transformer backbone: the denoiser's masks, the LeRobot policy type, training, sampling."""

from __future__ import annotations

import json
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

from kdpe_gym.cli import main
from kdpe_gym.manipulation.policies.diffusion_transformer import (
    DiffusionTransformerConfig,
    TransformerDenoiser,
)
from kdpe_gym.manipulation.policies.diffusion_transformer.denoiser import causal_masks
from kdpe_gym.manipulation.training.presets import get_preset
from kdpe_gym.manipulation.training.trainer import train
from tests.manipulation.training.synthetic_data import make_dataset

H, D, OBS, COND = 16, 10, 2, 19
TINY = get_preset("cpu-small").with_overrides(
    steps=4, batch_size=8, n_layer=1, n_head=2, n_emb=16, save_freq=4, warmup_steps=1
)
TOY = "tests.manipulation.wrappers.toy_env:KDPEToyReach-v0"


def _denoiser(causal: bool = True, seed: int = 0) -> TransformerDenoiser:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = TransformerDenoiser(D, H, OBS, COND, n_layer=2, n_head=2, n_emb=32, causal=causal)
    return net.eval()


def _inputs(batch: int = 3, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    sample = torch.randn(batch, H, D, generator=g)
    timestep = torch.randint(0, 100, (batch,), generator=g)
    cond = torch.randn(batch, OBS * COND, generator=g)
    return sample, timestep, cond


def _changed_positions(a: torch.Tensor, b: torch.Tensor) -> list[int]:
    """Horizon indices where two (B, H, D) outputs differ."""
    return torch.nonzero((a - b).abs().amax(dim=(0, 2)) > 1e-6).flatten().tolist()


# ---- the denoiser -----------------------------------------------------------------------


def test_denoiser_has_the_unet_call_signature_and_shapes():
    net = _denoiser()
    sample, timestep, cond = _inputs()
    out = net(sample, timestep, global_cond=cond)
    assert out.shape == (3, H, D) and torch.isfinite(out).all()
    # A scalar timestep broadcasts over the batch.
    same_t = torch.full((3,), 7)
    torch.testing.assert_close(net(sample, 7, cond), net(sample, same_t, cond))
    torch.testing.assert_close(net(sample, torch.tensor(7), cond), net(sample, same_t, cond))
    with pytest.raises(ValueError, match=r"sample must have shape \(B, 16, 10\)"):
        net(sample[:, :8], timestep, cond)
    with pytest.raises(ValueError, match="2 observation steps"):
        net(sample, timestep, cond[:, :COND])


def test_masks_block_the_future_only():
    self_mask, memory_mask = causal_masks(horizon=4, n_obs_steps=2)
    assert self_mask.tolist() == [
        [False, True, True, True],
        [False, False, True, True],
        [False, False, False, True],
        [False, False, False, False],
    ]
    # Column 0 (the timestep) is always visible; observation k from action token k on.
    assert memory_mask.tolist() == [[False, False, True]] + [[False, False, False]] * 3


def test_causal_self_attention_hides_later_action_tokens():
    net = _denoiser(causal=True)
    sample, timestep, cond = _inputs()
    perturbed = sample.clone()
    perturbed[:, 5] += 1.0
    changed = _changed_positions(net(sample, timestep, cond), net(perturbed, timestep, cond))
    assert changed == list(range(5, H))


def test_causal_cross_attention_hides_later_observation_steps():
    net = _denoiser(causal=True)
    sample, timestep, cond = _inputs()
    later = cond.clone()
    later[:, COND:] += 1.0  # observation step 1 only
    assert _changed_positions(net(sample, timestep, cond), net(sample, timestep, later)) == list(
        range(1, H)
    )
    earlier = cond.clone()
    earlier[:, :COND] += 1.0  # observation step 0 is visible to every action token
    assert _changed_positions(net(sample, timestep, cond), net(sample, timestep, earlier)) == list(
        range(H)
    )


def test_non_causal_attention_sees_every_token():
    net = _denoiser(causal=False)
    sample, timestep, cond = _inputs()
    perturbed = sample.clone()
    perturbed[:, H - 1] += 1.0
    changed = _changed_positions(net(sample, timestep, cond), net(perturbed, timestep, cond))
    assert changed == list(range(H))
    later = cond.clone()
    later[:, COND:] += 1.0
    assert _changed_positions(net(sample, timestep, cond), net(sample, timestep, later)) == list(
        range(H)
    )


def test_batch_rows_are_independent_and_permutation_equivariant():
    net = _denoiser()
    sample, timestep, cond = _inputs(batch=5)
    perm = torch.tensor([3, 0, 4, 1, 2])
    out = net(sample, timestep, cond)
    torch.testing.assert_close(net(sample[perm], timestep[perm], cond[perm]), out[perm])
    torch.testing.assert_close(net(sample[2:3], timestep[2:3], cond[2:3]), out[2:3])


def test_the_timestep_conditions_the_prediction():
    net = _denoiser()
    sample, _, cond = _inputs()
    assert not torch.allclose(net(sample, 1, cond), net(sample, 90, cond))


def test_config_validates_the_transformer_sizes():
    with pytest.raises(ValueError, match="divisible by n_head"):
        DiffusionTransformerConfig(n_emb=30, n_head=4)
    with pytest.raises(ValueError, match="p_drop_attn"):
        DiffusionTransformerConfig(p_drop_attn=1.0)
    with pytest.raises(ValueError, match="n_layer"):
        DiffusionTransformerConfig(n_layer=0)


def test_paper_and_cpu_presets_size_the_transformer():
    paper, cpu = get_preset("paper"), get_preset("cpu-small")
    # Diffusion Policy's transformer (train_diffusion_transformer_*_workspace.yaml).
    assert (paper.n_layer, paper.n_head, paper.n_emb) == (8, 4, 256)
    assert (paper.p_drop_emb, paper.p_drop_attn, paper.causal_attn) == (0.0, 0.3, True)
    assert (cpu.n_layer, cpu.n_head, cpu.n_emb) == (4, 4, 128)


# ---- the LeRobot policy type ---------------------------------------------------------------


def test_policy_type_saves_loads_and_resolves_through_lerobots_factory(tmp_path):
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from kdpe_gym.manipulation.policies.diffusion_transformer import (
        modeling_diffusion_transformer as modeling,
    )

    DiffusionTransformerPolicy = modeling.DiffusionTransformerPolicy

    config = DiffusionTransformerConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (9,)),
            "observation.environment_state": PolicyFeature(FeatureType.ENV, (10,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (10,))},
        n_layer=1,
        n_head=2,
        n_emb=16,
        device="cpu",
        push_to_hub=False,
    )
    assert config.type == "diffusion_transformer"
    assert get_policy_class("diffusion_transformer") is DiffusionTransformerPolicy
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        policy = DiffusionTransformerPolicy(config)
    assert isinstance(policy.diffusion.unet, TransformerDenoiser)
    assert policy.diffusion.unet.cond_dim == 19
    policy.save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["type"] == "diffusion_transformer" and saved["n_emb"] == 16
    loaded = DiffusionTransformerPolicy.from_pretrained(str(tmp_path))
    assert isinstance(loaded.config, DiffusionTransformerConfig)
    for key, value in policy.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key
    stats = {
        "observation.state": {"min": torch.zeros(9), "max": torch.ones(9)},
        "observation.environment_state": {"min": torch.zeros(10), "max": torch.ones(10)},
        "action": {"min": -torch.ones(10), "max": torch.ones(10)},
    }
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    batch = pre(
        {
            "observation.state": torch.full((9,), 0.5),
            "observation.environment_state": torch.full((10,), 0.5),
        }
    )
    # Min-max normalization to [-1, 1] and a batch dimension, as for LeRobot's diffusion.
    torch.testing.assert_close(batch["observation.state"], torch.zeros(1, 9))
    torch.testing.assert_close(post(torch.zeros(2, 10)), torch.zeros(2, 10))


# ---- training, sampling, the wrappers ------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("transformer") / "dataset", episodes=4, length=30)


@pytest.fixture(scope="module")
def checkpoint(dataset, tmp_path_factory):
    losses: list[float] = []
    out = train(
        dataset,
        tmp_path_factory.mktemp("transformer") / "ckpt",
        TINY,
        backbone="transformer",
        progress=False,
        on_step=lambda _step, loss: losses.append(loss),
    )
    assert len(losses) == TINY.steps and all(np.isfinite(losses))
    return out


def test_training_writes_a_diffusion_transformer_checkpoint(checkpoint, dataset):
    config = json.loads((checkpoint / "config.json").read_text())
    assert config["type"] == "diffusion_transformer"
    assert (config["n_layer"], config["n_head"], config["n_emb"]) == (1, 2, 16)
    assert (config["horizon"], config["n_obs_steps"], config["n_action_steps"]) == (16, 2, 8)
    assert config["do_mask_loss_for_padding"] is True
    assert json.loads((checkpoint / "kdpe_training.json").read_text())["backbone"] == "transformer"
    with pytest.raises(ValueError, match="same backbone"):
        train(dataset, checkpoint, TINY, backbone="cnn", resume=True, progress=False)


def test_train_command_line_accepts_the_transformer(dataset, tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["train", "--dataset", str(dataset), "--out", str(out), "--backbone", "transformer"]
    assert main([*args, "--steps", "1", "--batch-size", "8", "--no-progress"]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["type"] == "diffusion_transformer" and config["n_emb"] == 128
    assert "checkpoint written" in capsys.readouterr().out


def _observation(batch: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {
        "observation.state": torch.rand(batch, 2, 9, generator=g),
        "observation.environment_state": torch.rand(batch, 2, 10, generator=g),
    }


@pytest.mark.parametrize("scheduler", ["DDIM", "DDPM"])
def test_sampler_loads_the_checkpoint_and_populations_are_reproducible(checkpoint, scheduler):
    from kdpe_gym.manipulation.wrappers.sampler import (
        DiffusionPopulationSampler,
        decision_generator,
    )

    sampler = DiffusionPopulationSampler.from_pretrained(checkpoint, scheduler, 5)
    assert isinstance(sampler.policy.diffusion.unet, TransformerDenoiser)
    assert not sampler.policy.training  # dropout off: the seed alone fixes the population
    obs = _observation(2)

    def draw(decision: int) -> torch.Tensor:
        gens = [decision_generator(3, decision), decision_generator(4, decision)]
        return sampler.sample(obs, 6, gens).actions

    a, b, c = draw(1), draw(1), draw(2)
    assert a.shape == (2, 6, 16, 10) and torch.isfinite(a).all()
    assert torch.equal(a, b) and not torch.allclose(a, c)
    assert a[0].std(dim=0).mean() > 0


def test_kdpe_policy_runs_an_episode_on_the_toy_env(checkpoint):
    from kdpe_gym.manipulation.wrappers.policies import KDPEPolicy
    from tests.manipulation.wrappers.toy_env import TOY_HORIZON, TOY_ID

    policy = KDPEPolicy.from_pretrained(checkpoint, population_size=6, num_inference_steps=4)
    env = gym.make(TOY_ID)
    policy.check_env(env)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    steps = 0
    for _ in range(TOY_HORIZON):
        action = policy.act(obs)
        assert action.shape == (10,) and np.isfinite(action).all()
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            break
    assert [r.env_step for r in policy.records] == list(range(0, steps, 8))
    assert all(r.method == "kdpe" and r.scores.shape == (6,) for r in policy.records)


def test_lerobot_eval_runs_the_checkpoint_directly_and_under_kdpe(
    checkpoint, tmp_path, monkeypatch
):
    from lerobot.scripts.lerobot_eval import eval_main

    common = [
        "--env.discover_packages_path=kdpe_gym.manipulation.wrappers.lerobot_plugin",
        "--env.type=kdpe_gym",
        f"--env.env_id={TOY}",
        "--policy.device=cpu",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
    ]
    # In this process the type is registered by the imports above. (LeRobot 0.6.1 forwards
    # --policy.discover_packages_path to the config as an override when --policy.path is given,
    # so a fresh lerobot-eval process needs the type imported by the env plug-in instead.)
    runs = {
        "direct": [
            f"--policy.path={checkpoint}",
            "--policy.num_inference_steps=4",
        ],
        "kdpe": [
            "--policy.type=kdpe",
            f"--policy.checkpoint={checkpoint}",
            "--policy.population_size=4",
            "--policy.num_inference_steps=4",
        ],
    }
    for name, policy_args in runs.items():
        out = tmp_path / name
        argv = ["lerobot-eval", *common, *policy_args, f"--output_dir={out}"]
        monkeypatch.setattr(sys, "argv", argv)
        eval_main()
        assert json.loads((out / "eval_info.json").read_text())["overall"]["n_episodes"] == 1
