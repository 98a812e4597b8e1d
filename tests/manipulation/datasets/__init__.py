"""Tests of kdpe_gym.manipulation.datasets: experts, LeRobot I/O, robomimic HDF5, collection."""
