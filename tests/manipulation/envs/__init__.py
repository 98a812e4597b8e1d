"""Tests of kdpe_gym.manipulation.envs and kdpe_gym.registry."""
