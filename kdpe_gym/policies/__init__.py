"""LeRobot policy types defined by kdpe-gym (importing a subpackage registers its type).

- ``diffusion_transformer``: Diffusion Policy with a time-series transformer denoiser.

``lerobot-eval --policy.discover_packages_path=kdpe_gym.policies`` imports them all.
"""

from kdpe_gym.policies import diffusion_transformer

__all__ = ["diffusion_transformer"]
