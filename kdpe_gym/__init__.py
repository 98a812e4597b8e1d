"""kdpe-gym: Gymnasium environments, LeRobot dataset adapters and KDPE trajectory selection.

Importing the package registers every environment id with Gymnasium (namespace ``kdpe_gym``)
and keeps the previous release's import paths working (:mod:`kdpe_gym.moved_modules`).
"""

from kdpe_gym import moved_modules
from kdpe_gym.registry import register_envs

__version__ = "0.2.0"

moved_modules.install()
register_envs()
