"""kdpe-gym: Gymnasium environments, LeRobot dataset adapters and KDPE trajectory selection.

Importing the package registers every environment id with Gymnasium (namespace ``kdpe_gym``).
"""

from kdpe_gym.registry import register_envs

__version__ = "0.1.0"

register_envs()
