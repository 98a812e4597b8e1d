"""Shape samples through the grasp environment's own code (``kdpe_gym.grasping``).

:class:`GraspEnvSource` answers ``sample(split, seed)`` with exactly what
``gym.make("kdpe_gym/GraspPartialView-v0", split=split, objects=objects).reset(seed=seed)`` shows:
the (model, view) pair is the env's :func:`~kdpe_gym.grasping.splits.sample_episode`, the
settled scene and depth capture its :func:`~kdpe_gym.grasping.views.render_view`, the
partial cloud its resampling, the ground truth its surface sampler and the normalised frame its
complete-object box. What the models train on is therefore what the env's agents see.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from kdpe_gym.grasping.completion.frame import NormalisedFrame
from kdpe_gym.grasping.completion.sources import (
    COMPLETE_POINTS,
    PARTIAL_POINTS,
    ShapeSample,
    check_split,
)


@dataclass(frozen=True)
class GraspEnvSource:
    """(partial, complete) pairs of the grasp env's objects, splits and camera.

    Attributes:
        objects: the env's object set (``"procedural"``, ``"robosuite"`` or a folder).
        num_points: partial points (the env's ``num_points``).
        complete_points: ground-truth surface points.
        depth_noise: the env's Gaussian depth noise (metres); 0 by default, as the env.
    """

    objects: str = "procedural"
    num_points: int = PARTIAL_POINTS
    complete_points: int = COMPLETE_POINTS
    depth_noise: float = 0.0

    def describe(self) -> dict[str, Any]:
        """JSON-safe description, with the object set's fingerprint (a changed set is noticed
        on ``--resume``)."""
        from kdpe_gym.grasping.objects import object_set

        return {
            "source": "grasp-env",
            "fingerprint": object_set(self.objects).fingerprint(),
            **self.__dict__,
        }

    def _view(self, split: str, seed: int):
        """The env's objects, (model, view) and settled, captured scene for ``seed``."""
        from kdpe_gym.grasping.objects import object_set
        from kdpe_gym.grasping.splits import sample_episode
        from kdpe_gym.grasping.views import render_view

        check_split(split)
        objects = object_set(self.objects)
        model, view = sample_episode(objects, split, seed)
        scene_view = render_view(
            objects, model, view, depth_noise=self.depth_noise, noise_seed=seed
        )
        return objects, model, view, scene_view

    def surface(self, split: str, seed: int, count: int, surface_seed: int) -> np.ndarray:
        """``count`` world-frame points on the complete surface of ``seed``'s object, drawn
        with ``surface_seed`` (an independent draw of the ground truth when it differs from
        ``seed``, e.g. the perfect completion of
        :mod:`kdpe_gym.grasping.completion.diagnostics`)."""
        scene_view = self._view(split, seed)[3]
        points = scene_view.ground_truth_points(count, seed=surface_seed)
        return np.asarray(points, dtype=np.float32)  # as sample()'s ground truth

    def sample(self, split: str, seed: int) -> ShapeSample:
        """The pair the env shows for ``reset(seed=seed)`` in ``split``."""
        objects, model, view, scene_view = self._view(split, seed)
        env_frame = scene_view.normalised_frame()
        center = np.asarray(env_frame.center, dtype=np.float64)
        frame = NormalisedFrame(
            (float(center[0]), float(center[1]), float(center[2])), float(env_frame.scale)
        )
        complete = scene_view.ground_truth_points(self.complete_points, seed=seed)
        return ShapeSample(
            partial=np.asarray(scene_view.points(self.num_points), dtype=np.float32),
            complete=np.asarray(complete, dtype=np.float32),
            camera_pose=np.asarray(scene_view.camera_pose, dtype=np.float32),
            frame=frame,
            split=split,
            model=int(model),
            view=int(view),
            family=objects.model_info(model).family,
            num_visible=scene_view.num_visible,
        )
