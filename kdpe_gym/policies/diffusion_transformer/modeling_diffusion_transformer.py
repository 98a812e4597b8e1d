"""``DiffusionTransformerPolicy``: LeRobot's Diffusion Policy with :class:`TransformerDenoiser`.

:class:`DiffusionTransformerModel` is LeRobot's ``DiffusionModel`` — same observation encoders,
same global conditioning, same sampling loop and loss — built with the transformer in place of
the UNet. The network keeps the attribute name ``unet`` so every caller of LeRobot's model
(``conditional_sample``, ``compute_loss``, kdpe-gym's population sampler) runs it unchanged.

``save_pretrained`` / ``from_pretrained`` are LeRobot's; the checkpoint's ``config.json`` says
``"type": "diffusion_transformer"``. LeRobot finds this class from the config by its naming
convention (``configuration_*`` → ``modeling_*``), so ``lerobot-eval --policy.path=CKPT`` works
once the package is imported (``--policy.discover_packages_path=kdpe_gym.policies``).
"""

from __future__ import annotations

import torch
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionModel,
    DiffusionPolicy,
    DiffusionRgbEncoder,
    _make_noise_scheduler,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.import_utils import require_package
from torch import nn

from kdpe_gym.policies.diffusion_transformer.configuration_diffusion_transformer import (
    POLICY_TYPE,
    DiffusionTransformerConfig,
)
from kdpe_gym.policies.diffusion_transformer.denoiser import TransformerDenoiser


class DiffusionTransformerModel(DiffusionModel):
    """LeRobot's ``DiffusionModel`` whose ``unet`` is a :class:`TransformerDenoiser`."""

    def __init__(self, config: DiffusionTransformerConfig) -> None:
        # DiffusionModel.__init__ would build a UNet first; build the same parts without it.
        nn.Module.__init__(self)
        self.config = config
        step_dim = config.robot_state_feature.shape[0]
        if config.image_features:
            num_images = len(config.image_features)
            if config.use_separate_rgb_encoder_per_camera:
                encoders = [DiffusionRgbEncoder(config) for _ in range(num_images)]
                self.rgb_encoder = nn.ModuleList(encoders)
                step_dim += encoders[0].feature_dim * num_images
            else:
                self.rgb_encoder = DiffusionRgbEncoder(config)
                step_dim += self.rgb_encoder.feature_dim * num_images
        if config.env_state_feature:
            step_dim += config.env_state_feature.shape[0]
        self.unet = TransformerDenoiser(
            action_dim=config.action_feature.shape[0],
            horizon=config.horizon,
            n_obs_steps=config.n_obs_steps,
            cond_dim=step_dim,
            n_layer=config.n_layer,
            n_head=config.n_head,
            n_emb=config.n_emb,
            p_drop_emb=config.p_drop_emb,
            p_drop_attn=config.p_drop_attn,
            causal=config.causal_attn,
        )
        if config.compile_model:
            self.unet = torch.compile(self.unet, mode=config.compile_mode)
        self.noise_scheduler = _make_noise_scheduler(
            config.noise_scheduler_type,
            num_train_timesteps=config.num_train_timesteps,
            beta_start=config.beta_start,
            beta_end=config.beta_end,
            beta_schedule=config.beta_schedule,
            clip_sample=config.clip_sample,
            clip_sample_range=config.clip_sample_range,
            prediction_type=config.prediction_type,
        )
        self.num_inference_steps = (
            config.num_train_timesteps
            if config.num_inference_steps is None
            else config.num_inference_steps
        )


class DiffusionTransformerPolicy(DiffusionPolicy):
    """Diffusion Policy (LeRobot) with a time-series transformer denoiser."""

    config_class = DiffusionTransformerConfig
    name = POLICY_TYPE

    def __init__(self, config: DiffusionTransformerConfig, **kwargs) -> None:
        require_package("diffusers", extra="diffusion")
        if not isinstance(config, DiffusionTransformerConfig):
            raise TypeError(
                f"DiffusionTransformerPolicy needs a DiffusionTransformerConfig, got "
                f"{type(config).__name__}; use DiffusionPolicy for 'diffusion' checkpoints"
            )
        # DiffusionPolicy.__init__ would build the UNet model; set up the same state instead.
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self._queues = None
        self.diffusion = DiffusionTransformerModel(config)
        self.reset()
