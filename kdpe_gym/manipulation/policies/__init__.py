"""LeRobot policy types defined by kdpe-gym (importing a subpackage registers its type).

- ``diffusion_transformer``: Diffusion Policy with a time-series transformer denoiser;
- ``diffusion_min_range``: LeRobot's UNet Diffusion Policy whose min-max normalization keeps a
  minimum range (what ``lerobot-train`` needs to train the thesis setting).

``lerobot-train`` / ``lerobot-eval --policy.discover_packages_path=kdpe_gym.manipulation.policies``
imports
them all.
"""

from kdpe_gym.manipulation.policies import diffusion_min_range, diffusion_transformer

__all__ = ["diffusion_min_range", "diffusion_transformer"]
