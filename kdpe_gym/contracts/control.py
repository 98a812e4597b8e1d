"""The control rate of the manipulation envs, declared once.

Every robosuite task here is stepped at 20 Hz (robomimic's rate): the env passes it to
robosuite as ``control_freq``, it is the frame rate of every dataset (LeRobot's ``fps``) and of
rendered videos, and training turns frame offsets into LeRobot ``delta_timestamps`` with it.
"""

from __future__ import annotations

CONTROL_FREQUENCY_HZ: int = 20
"""Control steps per second: robosuite's ``control_freq``, the datasets' ``fps``."""
