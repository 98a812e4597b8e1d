"""The scene as the thesis' visualizer shows it: a point cloud from depth renders, and images.

A simulator has meshes, a real robot does not; drawing the scene as the point cloud of RGB-D
cameras works for both (thesis Fig. 8.5). :func:`capture_cameras` renders colour and metric
depth from named cameras of a robosuite scene with robosuite's own camera utilities
(intrinsics, OpenCV-convention extrinsics, depth linearisation); :func:`depth_to_points`
back-projects any pinhole depth image, so real RGB-D frames go through the same path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kdpe_gym.errors import InputError


@dataclass(frozen=True)
class CameraCapture:
    """One RGB-D frame of a calibrated camera.

    Attributes:
        name: the camera's name.
        rgb: (H, W, 3) uint8, upright (row 0 at the top).
        depth: (H, W) float32 metres along the optical axis, same orientation as ``rgb``.
        intrinsics: (3, 3) pinhole matrix K (pixels).
        camera_to_world: (4, 4) pose of the camera, OpenCV axes (x right, y down, z forward).
    """

    name: str
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    camera_to_world: np.ndarray


def robosuite_sim(env: Any) -> Any:
    """The robosuite ``MjSim`` behind a kdpe-gym env (through wrappers), or ``None``."""
    base = getattr(env, "unwrapped", env)
    sim = getattr(base, "sim", None)
    return sim if sim is not None and hasattr(sim, "render") else None


def capture_cameras(
    env: Any, cameras: Sequence[str], size: tuple[int, int] = (128, 128)
) -> list[CameraCapture]:
    """Render colour and metric depth from ``cameras`` of the env's robosuite scene.

    The env must render offscreen (kdpe-gym envs do with ``render_mode="rgb_array"``).
    Rendering does not touch the physics, so a rollout is the same with or without it.
    """
    if not cameras:
        return []
    from robosuite.utils import camera_utils

    sim = robosuite_sim(env)
    if sim is None:
        raise InputError(
            f"{type(getattr(env, 'unwrapped', env)).__name__} has no robosuite simulator to "
            "render depth from; scene point clouds need a kdpe-gym robosuite env"
        )
    known = [sim.model.camera_id2name(i) for i in range(sim.model.ncam)]
    unknown = [c for c in cameras if c not in known]
    if unknown:
        raise InputError(f"unknown camera(s) {unknown}; this scene has {known}")
    height, width = int(size[0]), int(size[1])
    captures = []
    for name in cameras:
        rgb, depth = sim.render(width=width, height=height, camera_name=name, depth=True)
        # MuJoCo renders bottom row first (OpenGL); flip both to the usual image orientation.
        rgb = np.ascontiguousarray(rgb[::-1], dtype=np.uint8)
        metric = camera_utils.get_real_depth_map(sim, depth[::-1])
        captures.append(
            CameraCapture(
                name=name,
                rgb=rgb,
                depth=np.ascontiguousarray(metric, dtype=np.float32),
                intrinsics=camera_utils.get_camera_intrinsic_matrix(sim, name, height, width),
                camera_to_world=camera_utils.get_camera_extrinsic_matrix(sim, name),
            )
        )
    return captures


def depth_to_points(
    depth: np.ndarray, intrinsics: np.ndarray, camera_to_world: np.ndarray, max_depth: float = 5.0
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a pinhole depth image to world points.

    Returns the (M, 3) world points of the pixels with ``0 < depth < max_depth`` and the (H, W)
    mask of those pixels (to pick their colours). ``camera_to_world`` uses OpenCV axes.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise InputError(f"a depth image must have shape (H, W), got {depth.shape}")
    k = np.asarray(intrinsics, dtype=np.float64)
    rows, cols = np.indices(depth.shape)
    valid = np.isfinite(depth) & (depth > 0) & (depth < max_depth)
    z = depth[valid]
    x = (cols[valid] - k[0, 2]) * z / k[0, 0]
    y = (rows[valid] - k[1, 2]) * z / k[1, 1]
    camera_points = np.stack([x, y, z, np.ones_like(z)], axis=1)
    world = camera_points @ np.asarray(camera_to_world, dtype=np.float64).T
    return world[:, :3], valid


def scene_point_cloud(
    captures: Sequence[CameraCapture],
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
    max_depth: float = 5.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The fused cloud of several captures: (M, 3) float32 points and (M, 3) uint8 colours,
    optionally cropped to the box ``bounds = (low, high)``."""
    points, colors = [], []
    for capture in captures:
        world, valid = depth_to_points(
            capture.depth, capture.intrinsics, capture.camera_to_world, max_depth
        )
        points.append(world)
        colors.append(capture.rgb[valid])
    cloud = np.concatenate(points) if points else np.zeros((0, 3))
    rgb = np.concatenate(colors) if colors else np.zeros((0, 3), np.uint8)
    if bounds is not None:
        low, high = (np.asarray(b, dtype=np.float64) for b in bounds)
        inside = np.all((cloud >= low) & (cloud <= high), axis=1)
        cloud, rgb = cloud[inside], rgb[inside]
    return cloud.astype(np.float32), rgb.astype(np.uint8)


def workspace_bounds(env: Any, margin: float = 0.15) -> tuple[np.ndarray, np.ndarray] | None:
    """The task's workspace box widened by ``margin`` metres on every side (the crop of the
    scene cloud), or ``None`` for an env without a task spec."""
    task = getattr(getattr(env, "unwrapped", env), "task", None)
    low = getattr(task, "workspace_low", None)
    high = getattr(task, "workspace_high", None)
    if low is None or high is None:
        return None
    low = np.asarray(low, dtype=np.float64) - margin
    high = np.asarray(high, dtype=np.float64) + margin
    return low, high
