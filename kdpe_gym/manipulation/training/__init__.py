"""Training Diffusion Policy through LeRobot: presets, normalization, the loop, the CLI."""
