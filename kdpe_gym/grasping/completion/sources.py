"""Where (partial view, complete shape) pairs come from: one sample per (split, seed).

A :class:`ShapeSource` answers ``sample(split, seed)`` with a :class:`ShapeSample`: the observed
partial cloud and the ground-truth surface of one (model, view), both in the world frame, the
camera pose and the thesis' normalised frame of the complete object. The split protocol is the
thesis' (ch. 6): ``train`` (training models × training views), ``holdout_views`` (training
models × views never used for training), ``holdout_models`` (models never used for training).

- :class:`GraspEnvSource` reads them through the grasp environment
  (``kdpe_gym/GraspPartialView-v0``): the same objects, splits, camera and cloud the benchmark's
  agents see, so what is trained on is what the env shows.
- :class:`PrimitiveSource` builds them from trimesh primitives (boxes, cylinders, capsules,
  ellipsoids, cones) seen by a pinhole camera, without any simulator: convex shapes, so a
  surface point is visible exactly when its normal faces the camera. It keeps the tests and the
  models' development independent of the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import trimesh

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.clouds import resample_to
from kdpe_gym.grasping.completion.frame import NormalisedFrame

SPLITS = ("train", "holdout_views", "holdout_models")
PARTIAL_POINTS = 2048
COMPLETE_POINTS = 16384


@dataclass(frozen=True)
class ShapeSample:
    """One (partial view, complete shape) pair, world frame.

    Attributes:
        partial: (N, 3) observed points.
        complete: (M, 3) points sampled on the complete object's surface.
        camera_pose: (4, 4) world-from-camera.
        frame: the complete object's normalised frame.
        split, model, view: which split, model index and view index.
        family: the object family (``box``, ``mug``, …).
        num_visible: how many points the camera saw before resampling to N.
    """

    partial: np.ndarray
    complete: np.ndarray
    camera_pose: np.ndarray
    frame: NormalisedFrame
    split: str
    model: int
    view: int
    family: str
    num_visible: int


class ShapeSource(Protocol):
    """Anything that gives the shape sample of a (split, seed)."""

    def describe(self) -> dict[str, Any]:
        """JSON-safe description (written to a dataset's manifest)."""
        ...

    def sample(self, split: str, seed: int) -> ShapeSample:
        """The pair the env would show for ``seed`` in ``split``."""
        ...

    def surface(self, split: str, seed: int, count: int, surface_seed: int) -> np.ndarray:
        """``count`` world-frame points on the complete surface of ``seed``'s object, drawn
        with ``surface_seed``."""
        ...


def check_split(split: str) -> str:
    """``split`` if it is one of :data:`SPLITS`, else :class:`InputError`."""
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}; choose one of {SPLITS}")
    return split


PRIMITIVE_FAMILIES = ("box", "cylinder", "capsule", "ellipsoid", "cone")


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-from-camera pose of a camera at ``eye`` looking at ``target`` (OpenCV axes: z
    forward, y down)."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    right = right / np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, eye
    return pose


@dataclass(frozen=True)
class PrimitiveSource:
    """Convex trimesh primitives of graspable size on a table, seen from a fixed camera.

    Model ``m`` is family ``m % 5`` with sizes drawn from ``(seed, m)``; every fourth model of a
    family (``(m // 5) % 4 == 3``) is held out. Each model has ``views_per_model`` orientations
    drawn from ``(seed, m, v)``; views with ``v % 4 == 3`` are the holdout views.
    """

    num_models: int = 40
    views_per_model: int = 16
    seed: int = 0
    num_points: int = PARTIAL_POINTS
    complete_points: int = COMPLETE_POINTS

    def describe(self) -> dict[str, Any]:
        """JSON-safe description."""
        return {"source": "primitives", **self.__dict__}

    def is_holdout_model(self, model: int) -> bool:
        """Whether ``model`` is one of the held-out models."""
        return (model // len(PRIMITIVE_FAMILIES)) % 4 == 3

    def _candidates(self, split: str) -> tuple[list[int], list[int]]:
        models = [
            m
            for m in range(self.num_models)
            if self.is_holdout_model(m) == (split == "holdout_models")
        ]
        views = [
            v for v in range(self.views_per_model) if (v % 4 == 3) == (split == "holdout_views")
        ]
        if split == "holdout_models":
            views = list(range(self.views_per_model))
        if not models or not views:
            raise InputError(
                f"{self} has no (model, view) in split {split!r}: use more models or views"
            )
        return models, views

    def mesh(self, model: int) -> tuple[trimesh.Trimesh, str]:
        """Model ``model``'s mesh (object frame, metres) and its family."""
        family = PRIMITIVE_FAMILIES[model % len(PRIMITIVE_FAMILIES)]
        rng = np.random.default_rng([self.seed, model])
        if family == "box":
            mesh = trimesh.creation.box(extents=rng.uniform([0.03, 0.04, 0.05], [0.07, 0.10, 0.14]))
        elif family == "cylinder":
            mesh = trimesh.creation.cylinder(
                radius=rng.uniform(0.02, 0.035), height=rng.uniform(0.06, 0.15), sections=48
            )
        elif family == "capsule":
            mesh = trimesh.creation.capsule(
                height=rng.uniform(0.04, 0.10), radius=rng.uniform(0.02, 0.035), count=[24, 24]
            )
        elif family == "ellipsoid":
            mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
            mesh.apply_scale(rng.uniform([0.025, 0.03, 0.035], [0.04, 0.05, 0.07]))
        else:
            mesh = trimesh.creation.cone(
                radius=rng.uniform(0.03, 0.04), height=rng.uniform(0.07, 0.14), sections=48
            )
        return mesh, family

    def _posed(self, split: str, seed: int) -> tuple[int, int, trimesh.Trimesh, str]:
        """(model, view, mesh resting on the table in that view, family) of ``seed``."""
        models, views = self._candidates(check_split(split))
        rng = np.random.default_rng([seed, SPLITS.index(split)])
        model, view = int(rng.choice(models)), int(rng.choice(views))
        mesh, family = self.mesh(model)
        rotation = trimesh.transformations.random_rotation_matrix(
            np.random.default_rng([self.seed, model, view]).random(3)
        )
        mesh = mesh.copy()
        mesh.apply_transform(rotation)
        mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])  # resting on the table z = 0
        return model, view, mesh, family

    def surface(self, split: str, seed: int, count: int, surface_seed: int) -> np.ndarray:
        """``count`` world-frame points on the complete surface of ``seed``'s object, drawn
        with ``surface_seed`` (the sample's own ground truth when it equals ``seed``)."""
        model, view, mesh, _ = self._posed(split, seed)
        sampling = np.random.default_rng([self.seed, model, view, surface_seed])
        points = trimesh.sample.sample_surface(mesh, count, seed=sampling)[0]
        return np.asarray(points, dtype=np.float32)  # as sample()'s ground truth

    def sample(self, split: str, seed: int) -> ShapeSample:
        """The pair of ``seed`` in ``split``: (model, view) picked by the seed alone."""
        model, view, mesh, family = self._posed(split, seed)
        frame = NormalisedFrame.of_points(mesh.vertices)
        sampling = np.random.default_rng([self.seed, model, view, seed])
        complete, _ = trimesh.sample.sample_surface(mesh, self.complete_points, seed=sampling)
        eye = np.array([0.45, 0.0, 0.40])
        camera_pose = _look_at(eye, np.asarray(frame.center))
        candidates, faces = trimesh.sample.sample_surface(mesh, 4 * self.num_points, seed=sampling)
        facing = np.einsum("ij,ij->i", mesh.face_normals[faces], eye - candidates) > 0
        above_table = candidates[:, 2] > 1e-3
        visible = candidates[facing & above_table]
        return ShapeSample(
            partial=resample_to(visible, self.num_points).astype(np.float32),
            complete=np.asarray(complete, dtype=np.float32),
            camera_pose=camera_pose.astype(np.float32),
            frame=frame,
            split=split,
            model=model,
            view=view,
            family=family,
            num_visible=len(visible),
        )
