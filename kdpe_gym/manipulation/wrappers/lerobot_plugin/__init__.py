"""LeRobot plug-in: the ``kdpe_gym`` env type and the ``kdpe`` policy type.

Importing this package registers both with LeRobot's config registries, which is what
``lerobot-eval --env.discover_packages_path=kdpe_gym.manipulation.wrappers.lerobot_plugin`` does::

    lerobot-eval --env.discover_packages_path=kdpe_gym.manipulation.wrappers.lerobot_plugin \\
        --env.type=kdpe_gym --env.task=Lift \\
        --policy.type=kdpe --policy.checkpoint=CKPT --policy.selector=kdpe \\
        --policy.population_size=100 --eval.n_episodes=10 --eval.batch_size=1
"""

import kdpe_gym.manipulation.policies  # noqa: F401  (registers the diffusion_transformer policy type)
from kdpe_gym.manipulation.wrappers.lerobot_plugin.configuration_kdpe import KDPESelectionConfig
from kdpe_gym.manipulation.wrappers.lerobot_plugin.env_config import KDPEGymEnvConfig

__all__ = ["KDPEGymEnvConfig", "KDPESelectionConfig"]
