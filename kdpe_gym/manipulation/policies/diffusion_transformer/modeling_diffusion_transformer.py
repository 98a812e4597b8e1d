"""``DiffusionTransformerPolicy``: LeRobot's Diffusion Policy with :class:`TransformerDenoiser`.

:class:`DiffusionTransformerModel` is LeRobot's ``DiffusionModel`` — same observation encoders
(the config's ``image_encoder``, :mod:`kdpe_gym.manipulation.policies.image_encoders`), same global
conditioning, same sampling loop and loss — built with the transformer in place of the UNet
(:class:`kdpe_gym.manipulation.policies.diffusion_model.EncodedDiffusionModel`). The network keeps
the
attribute name ``unet`` so every caller of LeRobot's model (``conditional_sample``,
``compute_loss``, kdpe-gym's population sampler) runs it unchanged.

``save_pretrained`` / ``from_pretrained`` are LeRobot's; the checkpoint's ``config.json`` says
``"type": "diffusion_transformer"``. LeRobot finds this class from the config by its naming
convention (``configuration_*`` → ``modeling_*``), so ``lerobot-eval --policy.path=CKPT`` works
once the package is imported (``--policy.discover_packages_path=kdpe_gym.manipulation.policies``).
"""

from __future__ import annotations

from torch import nn

from kdpe_gym.manipulation.policies.diffusion_model import (
    EncodedDiffusionModel,
    EncodedDiffusionPolicy,
)
from kdpe_gym.manipulation.policies.diffusion_transformer.denoiser import TransformerDenoiser

from .configuration_diffusion_transformer import (
    POLICY_TYPE,
    DiffusionTransformerConfig,
)


class DiffusionTransformerModel(EncodedDiffusionModel):
    """LeRobot's ``DiffusionModel`` whose ``unet`` is a :class:`TransformerDenoiser`."""

    def make_denoiser(self, step_dim: int) -> nn.Module:
        """The transformer, one observation token of ``step_dim`` features per step."""
        config = self.config
        return TransformerDenoiser(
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


class DiffusionTransformerPolicy(EncodedDiffusionPolicy):
    """Diffusion Policy (LeRobot) with a time-series transformer denoiser."""

    config_class = DiffusionTransformerConfig
    name = POLICY_TYPE
    model_class = DiffusionTransformerModel
