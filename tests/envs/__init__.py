"""Tests of kdpe_gym.envs and kdpe_gym.registry."""
