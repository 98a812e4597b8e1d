"""LeRobot's diffusion model and policy with a choice of camera encoder and denoiser.

LeRobot's ``DiffusionModel.__init__`` always builds ``DiffusionRgbEncoder`` (a torchvision
ResNet) and the 1-D UNet. :class:`EncodedDiffusionModel` builds the same parts in the same order
— camera encoders (:func:`kdpe_gym.manipulation.policies.image_encoders.make_rgb_encoder`),
denoiser, noise
scheduler — with the encoder the config's ``image_encoder`` names and the denoiser a subclass
makes. Everything else (conditioning, sampling, loss) is LeRobot's, unchanged. With LeRobot's
ResNet encoder and UNet the parameters are created in LeRobot's order, so a seeded model has
LeRobot's initial weights, bit for bit.

:class:`EncodedDiffusionPolicy` is LeRobot's ``DiffusionPolicy`` whose model is the subclass's
``model_class``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import torch
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionModel,
    DiffusionPolicy,
    _make_noise_scheduler,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.import_utils import require_package
from torch import nn

from kdpe_gym.manipulation.policies.image_encoders import make_rgb_encoder


class EncodedDiffusionModel(DiffusionModel, ABC):
    """LeRobot's ``DiffusionModel`` with the configured camera encoder; subclasses give the
    denoiser (:meth:`make_denoiser`), kept under LeRobot's attribute name ``unet``."""

    def __init__(self, config: Any) -> None:
        nn.Module.__init__(self)  # DiffusionModel.__init__ would build LeRobot's parts
        self.config = config
        step_dim = config.robot_state_feature.shape[0]
        if config.image_features:
            num_images = len(config.image_features)
            if config.use_separate_rgb_encoder_per_camera:
                encoders = [make_rgb_encoder(config) for _ in range(num_images)]
                self.rgb_encoder = nn.ModuleList(encoders)
                step_dim += encoders[0].feature_dim * num_images
            else:
                self.rgb_encoder = make_rgb_encoder(config)
                step_dim += self.rgb_encoder.feature_dim * num_images
        if config.env_state_feature:
            step_dim += config.env_state_feature.shape[0]
        self.unet = self.make_denoiser(step_dim)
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

    @abstractmethod
    def make_denoiser(self, step_dim: int) -> nn.Module:
        """The network that denoises action trajectories, conditioned on ``n_obs_steps``
        observation features of width ``step_dim`` each (``self.config`` is set)."""


class EncodedDiffusionPolicy(DiffusionPolicy):
    """LeRobot's ``DiffusionPolicy`` whose model is ``model_class`` (set by subclasses, with
    their ``config_class`` and ``name``)."""

    model_class: ClassVar[type[EncodedDiffusionModel]]

    def __init__(self, config: Any, **kwargs) -> None:
        require_package("diffusers", extra="diffusion")
        if not isinstance(config, self.config_class):
            raise TypeError(
                f"{type(self).__name__} needs a {self.config_class.__name__}, got "
                f"{type(config).__name__}; load 'diffusion' checkpoints with LeRobot's "
                "DiffusionPolicy"
            )
        # DiffusionPolicy.__init__ would build LeRobot's model; set up the same state instead.
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self._queues = None
        self.diffusion = self.model_class(config)
        self.reset()
