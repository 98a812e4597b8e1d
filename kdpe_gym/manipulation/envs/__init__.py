"""Gymnasium environments over robosuite/MuJoCo tasks.

Importing this package keeps robosuite's routine notices (INFO lines, import-time set-up hints)
out of the output; its real warnings still show (see
:mod:`kdpe_gym.manipulation.envs.robosuite_logging`).
"""

from kdpe_gym.manipulation.envs.robosuite_logging import quiet_robosuite_logger

quiet_robosuite_logger()
