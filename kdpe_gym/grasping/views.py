"""One settled scene seen by the depth camera, with its ground truth: the env's and the data
generators' common entry point (usable without running a grasp).

:func:`prepare_view` builds (or reuses) the scene of a model, drops it in a view's orientation,
lets it settle and casts the depth camera; the :class:`SceneView` it returns gives the partial
cloud (resampled to any size), the ground-truth surface points, the object's mesh at its pose
and the thesis' normalised frame. :func:`render_view` does all of it in one call for one
(model, view) pair, caching one compiled scene per model in the process.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from kdpe_gym.grasping.camera import (
    CameraSpec,
    DepthView,
    cast_depth,
    look_at_pose,
    resample_cloud,
)
from kdpe_gym.grasping.gripper import ROBOTIQ_85, Hand
from kdpe_gym.grasping.objects import ObjectModel, ObjectSet, object_set
from kdpe_gym.grasping.scene import TABLE_TOP, GraspScene, Physics
from kdpe_gym.grasping.splits import Split, split_of, view_rotation


@dataclass(frozen=True)
class NormalisedFrame:
    """The thesis' normalised frame: ``p_norm = (p_world - center) / scale``.

    ``center`` is the centre of the complete object's axis-aligned (world-axes) bounding box at
    its settled pose and ``scale`` its largest side, so the object fills the unit cube
    [-0.5, 0.5]³ (touching two of its faces).
    """

    center: np.ndarray
    scale: float

    def to_normalised(self, points_world: np.ndarray) -> np.ndarray:
        """World points (N, 3) → normalised frame."""
        return (np.asarray(points_world, dtype=np.float64) - self.center) / self.scale

    def to_world(self, points_normalised: np.ndarray) -> np.ndarray:
        """Normalised points (N, 3) → world frame."""
        return np.asarray(points_normalised, dtype=np.float64) * self.scale + self.center

    @property
    def matrix(self) -> np.ndarray:
        """The 4×4 normalised-from-world transform (homogeneous coordinates)."""
        out = np.eye(4) / self.scale
        out[3, 3] = 1.0
        out[:3, 3] = -self.center / self.scale
        return out


@dataclass
class SceneView:
    """A settled scene and one depth capture of it.

    Attributes:
        scene: the simulation (object at rest, hand parked); grasps can be executed on it.
        objects: the object set.
        model_index: which model.
        view_index: which view (drop orientation).
        camera: the camera's settings.
        camera_pose: world-from-camera 4×4 (OpenCV axes).
        depth: the capture (visible points before resampling, optional images).
    """

    scene: GraspScene
    objects: ObjectSet
    model_index: int
    view_index: int
    camera: CameraSpec
    camera_pose: np.ndarray
    depth: DepthView
    _gt_cache: dict = field(default_factory=dict, repr=False)

    @property
    def model(self) -> ObjectModel:
        """The object model."""
        return self.scene.object_model

    @property
    def split(self) -> Split:
        """The split (model, view) belongs to."""
        return split_of(self.objects, self.model_index, self.view_index)

    @property
    def camera_intrinsics(self) -> np.ndarray:
        """3×3 pinhole matrix (pixels)."""
        return self.camera.intrinsics()

    @property
    def visible_points(self) -> np.ndarray:
        """Every visible object point (M, 3), world frame, float64, before resampling."""
        return self.depth.points

    @property
    def num_visible(self) -> int:
        """How many object pixels the camera saw."""
        return len(self.depth.points)

    def points(self, n: int = 2048) -> np.ndarray:
        """The partial cloud resampled to exactly ``n`` points (float32, world frame)."""
        return resample_cloud(self.depth.points, n)

    @property
    def table_height(self) -> float:
        """z of the table's top surface (world)."""
        return TABLE_TOP

    @property
    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the object frame where the object settled."""
        return self.scene.settled_position.copy(), self.scene.settled_rotation.copy()

    def to_world(self, points_object: np.ndarray) -> np.ndarray:
        """Object-frame points at the settled pose, in the world frame."""
        pos, rot = self.object_pose
        return np.asarray(points_object, dtype=np.float64) @ rot.T + pos

    def ground_truth_points(
        self, n: int = 16384, seed: int = 0, with_normals: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """``n`` points uniformly on the complete object's surface, world frame (float64);
        with ``with_normals`` also their outward unit normals."""
        key = (int(n), int(seed))
        if key not in self._gt_cache:
            self._gt_cache[key] = self.model.sample_surface(n, seed=seed, with_normals=True)
        pts, nrm = self._gt_cache[key]
        _, rot = self.object_pose
        world = self.to_world(pts)
        return (world, nrm @ rot.T) if with_normals else world

    def object_mesh(self):
        """The model's mesh (``trimesh.Trimesh``) at its settled pose, world frame."""
        mesh = self.model.mesh()
        mesh.vertices = self.to_world(np.asarray(mesh.vertices))
        return mesh

    def normalised_frame(self) -> NormalisedFrame:
        """The thesis' normalised frame of the complete object at its settled pose."""
        world = self.to_world(self.model.vertices)
        low, high = world.min(axis=0), world.max(axis=0)
        return NormalisedFrame(center=(low + high) / 2, scale=float((high - low).max()))


def prepare_view(
    scene: GraspScene,
    objects: ObjectSet,
    model_index: int,
    view_index: int,
    *,
    camera: CameraSpec | None = None,
    depth_noise: float = 0.0,
    rng: np.random.Generator | None = None,
    full_image: bool = False,
) -> SceneView:
    """Drop the scene's object in view ``view_index``, settle it, cast the camera."""
    camera = camera or CameraSpec()
    scene.drop(view_rotation(view_index))
    scene.settle()
    world = scene.object_to_world(scene.object_vertices)
    target = (world.min(axis=0) + world.max(axis=0)) / 2
    pose = look_at_pose(camera, target)
    depth = cast_depth(scene, camera, pose, full_image=full_image, depth_noise=depth_noise, rng=rng)
    return SceneView(scene, objects, int(model_index), int(view_index), camera, pose, depth)


class SceneCache:
    """Compiled scenes by model index, least recently used first out (one per model), all with
    one hand."""

    def __init__(
        self, objects: ObjectSet, physics: Physics, size: int = 8, hand: Hand = ROBOTIQ_85
    ) -> None:
        self.objects = objects
        self.physics = physics
        self.hand = hand
        self.size = max(1, int(size))
        self._scenes: OrderedDict[int, GraspScene] = OrderedDict()

    def get(self, model_index: int) -> GraspScene:
        """The scene of model ``model_index`` (compiled on first use)."""
        model_index = int(model_index)
        if model_index in self._scenes:
            self._scenes.move_to_end(model_index)
            return self._scenes[model_index]
        scene = GraspScene(self.objects.load(model_index), self.physics, self.hand)
        self._scenes[model_index] = scene
        while len(self._scenes) > self.size:
            self._scenes.popitem(last=False)
        return scene


@functools.lru_cache(maxsize=8)
def _process_cache(objects: ObjectSet, physics: Physics) -> SceneCache:
    return SceneCache(objects, physics, size=4)


def render_view(
    objects: str | Path | ObjectSet,
    model_index: int,
    view_index: int,
    *,
    camera: CameraSpec | None = None,
    depth_noise: float = 0.0,
    noise_seed: int = 0,
    physics: Physics | None = None,
    full_image: bool = False,
) -> SceneView:
    """Settle model ``model_index`` of ``objects`` in view ``view_index`` and capture it.

    The scene is compiled once per model and process (a small cache; not thread-safe: each
    call re-drops the object, so use one process or thread per generator). Depth noise, if
    any, is drawn from ``numpy.random.default_rng(noise_seed)``.
    """
    objs = object_set(objects)
    cache = _process_cache(objs, physics or Physics())
    rng = np.random.default_rng(noise_seed) if depth_noise > 0 else None
    return prepare_view(
        cache.get(model_index),
        objs,
        model_index,
        view_index,
        camera=camera,
        depth_noise=depth_noise,
        rng=rng,
        full_image=full_image,
    )
