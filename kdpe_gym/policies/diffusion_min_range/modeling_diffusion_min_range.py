"""``DiffusionMinRangePolicy``: LeRobot's ``DiffusionPolicy`` as type ``diffusion_min_range``.

Only the registered name and config class change, so the checkpoint's ``config.json`` says
``"type": "diffusion_min_range"`` and LeRobot's factory pairs it with the widening processors of
:mod:`.processor_diffusion_min_range`.
"""

from __future__ import annotations

from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

from kdpe_gym.policies.diffusion_min_range.configuration_diffusion_min_range import (
    POLICY_TYPE,
    DiffusionMinRangeConfig,
)


class DiffusionMinRangePolicy(DiffusionPolicy):
    """LeRobot's UNet Diffusion Policy, registered as ``diffusion_min_range``."""

    config_class = DiffusionMinRangeConfig
    name = POLICY_TYPE
