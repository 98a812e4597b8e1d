"""The depth camera: placement, intrinsics, depth by ray casting, the partial cloud, resampling.

Camera frame: OpenCV's — x right, y down, z forward (the optical axis); ``camera_pose`` is the
4×4 world-from-camera transform, ``camera_intrinsics`` the 3×3 matrix ``[[fx, 0, cx], [0, fy,
cy], [0, 0, 1]]`` in pixels, pixel ``(u, v)`` (column, row) looking along
``((u + 0.5 - cx) / fx, (v + 0.5 - cy) / fy, 1)``.

Placement (:func:`look_at_pose`): the camera looks at the centre of the settled object's
bounding box from :attr:`CameraSpec.distance` metres, at :attr:`CameraSpec.elevation` above the
horizontal, from azimuth :attr:`CameraSpec.azimuth` (0: from −y toward +y) — a fixed viewpoint
relative to where the object came to rest, so the view is set by the object's orientation (the
split's views) alone. The default is a 480×360 camera with a 58° horizontal field of view (an Intel
RealSense D435's colour optics at 3/4 of its 640×480 resolution) 0.5 m away, 45° above the
table.

Depth (:func:`cast_depth`) is exact ray casting on MuJoCo's geometry with ``mj_multiRay`` (no
OpenGL needed): the depth image holds the z-distance along the optical axis (0 where a ray hits
nothing), the object mask the pixels whose ray first hits an object geom. For the point cloud
only the pixels inside the projection of the object's bounding box are cast. Optional Gaussian
noise of standard deviation ``depth_noise`` metres is added to every depth, from the episode's
generator.

The cloud (:func:`resample_cloud`) is resampled to exactly N points: farthest-point sampling
(``fpsample``, from index 0) when more are visible, the visible points repeated in order
(``numpy.resize``) when fewer, all zeros when none.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from kdpe_gym.grasping.scene import GROUP_OBJECT, GraspScene


@dataclass(frozen=True)
class CameraSpec:
    """Where the depth camera is and what it sees.

    Attributes:
        width: image columns (pixels).
        height: image rows (pixels).
        fov_x: horizontal field of view (degrees).
        distance: camera-to-target distance (metres).
        elevation: angle above the table plane (degrees).
        azimuth: direction around the vertical (degrees; 0 looks along +y).
        max_depth: rays are cast this far (metres).
    """

    width: int = 480
    height: int = 360
    fov_x: float = 58.0
    distance: float = 0.5
    elevation: float = 45.0
    azimuth: float = 0.0
    max_depth: float = 3.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(f"camera images must be at least 8×8, got {self.width}×{self.height}")
        if not 1.0 < self.fov_x < 170.0:
            raise ValueError(f"fov_x must be in (1, 170) degrees, got {self.fov_x}")
        if self.distance <= 0:
            raise ValueError(f"camera distance must be positive, got {self.distance}")

    def intrinsics(self) -> np.ndarray:
        """The 3×3 pinhole matrix (square pixels, principal point at the image centre)."""
        fx = (self.width / 2) / np.tan(np.radians(self.fov_x) / 2)
        return np.array([[fx, 0.0, self.width / 2], [0.0, fx, self.height / 2], [0.0, 0.0, 1.0]])

    def fov_y(self) -> float:
        """Vertical field of view (degrees)."""
        fy = self.intrinsics()[1, 1]
        return float(np.degrees(2 * np.arctan((self.height / 2) / fy)))


def look_at_pose(spec: CameraSpec, target: np.ndarray) -> np.ndarray:
    """World-from-camera 4×4 (OpenCV axes) of a camera placed by ``spec`` aiming at ``target``."""
    el, az = np.radians(spec.elevation), np.radians(spec.azimuth)
    back = np.array([-np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    position = np.asarray(target, dtype=np.float64) + spec.distance * back
    z = -back
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = position
    return pose


def pixel_rays(spec: CameraSpec, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Camera-frame ray directions (N, 3) with z = 1 for pixel centres (rows, cols)."""
    k = spec.intrinsics()
    return np.stack(
        [(cols + 0.5 - k[0, 2]) / k[0, 0], (rows + 0.5 - k[1, 2]) / k[1, 1], np.ones(len(rows))],
        axis=1,
    )


def object_window(
    spec: CameraSpec, pose: np.ndarray, corners_world: np.ndarray, margin: int = 2
) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) of the image window holding the projection of the points."""
    rot, pos = pose[:3, :3], pose[:3, 3]
    cam = (corners_world - pos) @ rot
    k = spec.intrinsics()
    z = np.maximum(cam[:, 2], 1e-6)
    u = k[0, 0] * cam[:, 0] / z + k[0, 2]
    v = k[1, 1] * cam[:, 1] / z + k[1, 2]
    c0 = int(np.clip(np.floor(u.min()) - margin, 0, spec.width))
    c1 = int(np.clip(np.ceil(u.max()) + margin, 0, spec.width))
    r0 = int(np.clip(np.floor(v.min()) - margin, 0, spec.height))
    r1 = int(np.clip(np.ceil(v.max()) + margin, 0, spec.height))
    return r0, r1, c0, c1


@dataclass(frozen=True)
class DepthView:
    """One depth capture.

    Attributes:
        points: visible object points (M, 3), world frame, float64 (before resampling).
        pixels: their (row, col) (M, 2).
        depth: the depth image (H, W) float32 in metres, or ``None`` if only the cloud was cast.
        mask: the object mask (H, W) bool, or ``None``.
    """

    points: np.ndarray
    pixels: np.ndarray
    depth: np.ndarray | None
    mask: np.ndarray | None


def cast_depth(
    scene: GraspScene,
    spec: CameraSpec,
    pose: np.ndarray,
    *,
    full_image: bool = False,
    depth_noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> DepthView:
    """Ray-cast the camera (see the module docstring); the hand is never seen.

    Object rays are cast with ``mj_multiRay`` against the object's geoms only, inside the
    projection of its bounding box: the table cannot hide the object, since both ends of a
    camera-to-object ray lie above the table top. For the full image every other pixel gets the
    exact intersection of its ray with the table's top face (0 when it misses the table).
    """
    m, d = scene.model, scene.data
    corners = scene.object_to_world(_box_corners(scene.object_vertices))
    r0, r1, c0, c1 = object_window(spec, pose, corners)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    rows, cols = rows.ravel(), cols.ravel()
    n = len(rows)
    rot, origin = pose[:3, :3], pose[:3, 3]
    dirs_cam = pixel_rays(spec, rows, cols)
    norms = np.linalg.norm(dirs_cam, axis=1)
    unit = (dirs_cam @ rot.T) / norms[:, None]
    geomid = np.full(n, -1, dtype=np.int32)
    dist = np.full(n, -1.0, dtype=np.float64)
    groups = np.zeros(6, dtype=np.uint8)
    groups[GROUP_OBJECT] = 1
    if n:
        mujoco.mj_multiRay(
            m, d, origin.astype(np.float64), np.ascontiguousarray(unit.ravel()), groups, 1, -1,
            geomid, dist, None, n, spec.max_depth,
        )  # fmt: skip
    hit = (dist >= 0) & np.isin(geomid, scene.object_geoms)
    # depth along the optical axis: distance × cos(angle to the axis) = dist / |dirs_cam|
    z = np.where(hit, dist / norms, 0.0)
    if full_image:
        depth = table_depth(spec, pose)
        window = depth[r0:r1, c0:c1].ravel()
        window = np.where(hit, z, window)
        depth[r0:r1, c0:c1] = window.reshape(r1 - r0, c1 - c0)
        mask = np.zeros((spec.height, spec.width), dtype=bool)
        mask[r0:r1, c0:c1] = hit.reshape(r1 - r0, c1 - c0)
    if depth_noise > 0:
        if rng is None:
            raise ValueError("depth noise needs a generator (rng)")
        if full_image:
            valid = depth > 0
            depth = np.where(valid, depth + rng.normal(0.0, depth_noise, depth.shape), 0.0)
            depth = np.maximum(depth, 0.0)
            z = np.where(hit, depth[rows, cols], 0.0)
        else:
            z = np.where(hit, np.maximum(z + rng.normal(0.0, depth_noise, n), 0.0), 0.0)
    on_object = hit & (z > 0)
    pts_cam = dirs_cam[on_object] * z[on_object, None]
    points = pts_cam @ rot.T + origin
    pixels = np.stack([rows[on_object], cols[on_object]], axis=1)
    if full_image:
        return DepthView(points, pixels, depth.astype(np.float32), mask)
    return DepthView(points, pixels, None, None)


def table_depth(spec: CameraSpec, pose: np.ndarray) -> np.ndarray:
    """Depth image (H, W) of the bare table's top face (0 where a ray misses it)."""
    from kdpe_gym.grasping.scene import TABLE_HALF_SIZE, TABLE_TOP

    rows, cols = np.mgrid[0 : spec.height, 0 : spec.width]
    dirs_cam = pixel_rays(spec, rows.ravel(), cols.ravel())
    rot, origin = pose[:3, :3], pose[:3, 3]
    dirs = dirs_cam @ rot.T  # z_cam = 1, so the ray parameter is the depth itself
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (TABLE_TOP - origin[2]) / dirs[:, 2]
    hit_xy = origin[:2] + t[:, None] * dirs[:, :2]
    on_table = (
        (dirs[:, 2] < 0)
        & (t > 0)
        & (np.abs(hit_xy[:, 0]) <= TABLE_HALF_SIZE[0])
        & (np.abs(hit_xy[:, 1]) <= TABLE_HALF_SIZE[1])
        & (t <= spec.max_depth)
    )
    return np.where(on_table, t, 0.0).reshape(spec.height, spec.width)


def _box_corners(vertices: np.ndarray) -> np.ndarray:
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def resample_cloud(points: np.ndarray, n: int) -> np.ndarray:
    """Exactly ``n`` points (see the module docstring), float32."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return np.zeros((n, 3), dtype=np.float32)
    if len(points) == n:
        return points.astype(np.float32)
    if len(points) < n:
        return np.resize(points, (n, 3)).astype(np.float32)
    import fpsample

    idx = fpsample.bucket_fps_kdline_sampling(points.astype(np.float32), n, h=7, start_idx=0)
    return points[np.sort(np.asarray(idx, dtype=np.int64))].astype(np.float32)


def farthest_point_indices(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` farthest-point samples (``fpsample``, from index 0), sorted."""
    import fpsample

    points = np.asarray(points, dtype=np.float32)
    if n >= len(points):
        return np.arange(len(points))
    idx = fpsample.bucket_fps_kdline_sampling(points, n, h=7, start_idx=0)
    return np.sort(np.asarray(idx, dtype=np.int64))
