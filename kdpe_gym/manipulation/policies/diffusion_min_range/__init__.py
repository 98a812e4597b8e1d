"""``diffusion_min_range``: LeRobot's UNet Diffusion Policy with a minimum normalization range.

The network, loss and sampling are LeRobot's ``DiffusionPolicy``; the processor factory
differs: it widens near-constant min-max statistics before LeRobot's normalizer sees them
(:func:`kdpe_gym.manipulation.policies.normalization.widen_min_max`). Image policies may swap
LeRobot's
ResNet camera encoder for a compact CNN (``image_encoder="compact"``,
:mod:`kdpe_gym.manipulation.policies.image_encoders`). Putting the fix in the policy type's
processors is what lets LeRobot's own training loop (``lerobot-train``) train with it:
``lerobot-train --policy.discover_packages_path=kdpe_gym.manipulation.policies
--policy.type=diffusion_min_range ...``. Layout, LeRobot style:

- ``configuration_diffusion_min_range.py``: :class:`DiffusionMinRangeConfig`;
- ``modeling_diffusion_min_range.py``: ``DiffusionMinRangePolicy``;
- ``processor_diffusion_min_range.py``: its pre/post processors.
"""

from kdpe_gym.manipulation.policies.diffusion_min_range.configuration_diffusion_min_range import (
    POLICY_TYPE,
    DiffusionMinRangeConfig,
)

__all__ = ["POLICY_TYPE", "DiffusionMinRangeConfig"]
