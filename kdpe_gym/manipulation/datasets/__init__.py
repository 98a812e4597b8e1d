"""Demonstrations: scripted operators, LeRobot-format datasets, robomimic HDF5 conversion."""
