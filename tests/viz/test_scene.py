"""Depth back-projection, and the scene cloud of a robosuite task."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401
from kdpe_gym.errors import InputError
from kdpe_gym.viz.scene import (
    capture_cameras,
    depth_to_points,
    scene_point_cloud,
    workspace_bounds,
)


def test_depth_to_points_inverts_a_pinhole_projection():
    k = np.array([[50.0, 0, 20], [0, 50.0, 15], [0, 0, 1]])
    depth = np.full((30, 40), 2.0)
    depth[0, 0] = 0.0  # no return
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    points, valid = depth_to_points(depth, k, pose)
    assert valid.sum() == 30 * 40 - 1 and points.shape == (30 * 40 - 1, 3)
    np.testing.assert_allclose(points[:, 2], 5.0)
    # the principal point's pixel lies on the optical axis
    rows, cols = np.indices(depth.shape)
    centre = (rows[valid] == 15) & (cols[valid] == 20)
    np.testing.assert_allclose(points[centre][0], [1.0, 2.0, 5.0])
    # projecting back gives the pixel
    camera = points - pose[:3, 3]
    u = k[0, 0] * camera[:, 0] / camera[:, 2] + k[0, 2]
    np.testing.assert_allclose(u, cols[valid], atol=1e-9)
    with pytest.raises(InputError):
        depth_to_points(np.zeros(5), k, pose)


def test_lift_scene_cloud_shows_the_cube_where_it_is():
    env = gym.make("kdpe_gym/Lift-v0", render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=0)
        captures = capture_cameras(env, ["agentview", "sideview"], (96, 96))
        points, colors = scene_point_cloud(captures, workspace_bounds(env))
        with pytest.raises(InputError, match="unknown camera"):
            capture_cameras(env, ["nocam"])
    finally:
        env.close()
    assert points.shape[0] > 5000 and colors.shape == points.shape
    cube = obs["object"][:3]
    near = np.linalg.norm(points - cube, axis=1) < 0.025
    assert near.sum() > 20
    # Lift's cube is red: its points are redder than the scene on average
    assert colors[near, 0].mean() > colors[near, 1].mean() + 40
    low, high = workspace_bounds(env)
    assert np.all(points >= low) and np.all(points <= high)
