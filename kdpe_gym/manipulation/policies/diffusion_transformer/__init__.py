"""Diffusion Policy with a transformer denoiser (LeRobot policy type ``diffusion_transformer``).

Importing this package registers the type with LeRobot (``PreTrainedConfig``); LeRobot then
resolves its policy class and processors by naming convention. Layout, LeRobot style:

- ``denoiser.py``: :class:`TransformerDenoiser`, the network (UNet call signature);
- ``configuration_diffusion_transformer.py``: :class:`DiffusionTransformerConfig`;
- ``modeling_diffusion_transformer.py``: :class:`DiffusionTransformerPolicy`;
- ``processor_diffusion_transformer.py``: its pre/post processors (LeRobot diffusion's).
"""

from kdpe_gym.manipulation.policies.diffusion_transformer.denoiser import TransformerDenoiser

from .configuration_diffusion_transformer import (
    POLICY_TYPE,
    DiffusionTransformerConfig,
)

__all__ = ["POLICY_TYPE", "DiffusionTransformerConfig", "TransformerDenoiser"]
