"""Tests of kdpe_gym.datasets: experts, LeRobot I/O, robomimic HDF5, collection."""
