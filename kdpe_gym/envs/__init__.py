"""Gymnasium environments over robosuite/MuJoCo tasks."""
