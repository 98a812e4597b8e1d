"""``DiffusionMinRangePolicy``: LeRobot's ``DiffusionPolicy`` as type ``diffusion_min_range``.

The network is LeRobot's: camera encoders, 1-D UNet, sampling and loss. What the type adds is
its name and config class, so the checkpoint's ``config.json`` says
``"type": "diffusion_min_range"`` and LeRobot's factory pairs it with the widening processors of
:mod:`.processor_diffusion_min_range`, and the config's ``image_encoder``: LeRobot's ResNet
encoder (``"resnet"``, the default: the model is then LeRobot's ``DiffusionModel``, same
parameters in the same order) or the compact CNN (``"compact"``,
:mod:`kdpe_gym.manipulation.policies.image_encoders`).
"""

from __future__ import annotations

from lerobot.policies.diffusion.modeling_diffusion import DiffusionConditionalUnet1d
from torch import nn

from kdpe_gym.manipulation.policies.diffusion_min_range.configuration_diffusion_min_range import (
    POLICY_TYPE,
    DiffusionMinRangeConfig,
)
from kdpe_gym.manipulation.policies.diffusion_model import (
    EncodedDiffusionModel,
    EncodedDiffusionPolicy,
)


class DiffusionMinRangeModel(EncodedDiffusionModel):
    """LeRobot's ``DiffusionModel`` (UNet denoiser) with the configured camera encoder."""

    def make_denoiser(self, step_dim: int) -> nn.Module:
        """LeRobot's conditional 1-D UNet on ``n_obs_steps`` steps of ``step_dim`` features."""
        return DiffusionConditionalUnet1d(
            self.config, global_cond_dim=step_dim * self.config.n_obs_steps
        )


class DiffusionMinRangePolicy(EncodedDiffusionPolicy):
    """LeRobot's UNet Diffusion Policy, registered as ``diffusion_min_range``."""

    config_class = DiffusionMinRangeConfig
    name = POLICY_TYPE
    model_class = DiffusionMinRangeModel
