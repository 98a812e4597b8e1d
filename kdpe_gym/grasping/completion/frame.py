"""The thesis' normalised frame: the complete object's bounding box centred, its largest side 1.

Every completion model reads and writes points in this frame, where the object fills the unit
cube [-0.5, 0.5]³ and the 40³ evaluation grid is defined. Training data is normalised with the
*complete* object's box (the thesis' protocol); at grasp time only the partial view is known, so
:func:`estimate_frame_from_partial` gives a frame from the visible points alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NormalisedFrame:
    """World ↔ normalised-frame map ``p_norm = (p_world - center) / scale``.

    Attributes:
        center: (3,) the box centre in the world frame (metres).
        scale: the box's largest side (metres), > 0.
    """

    center: tuple[float, float, float]
    scale: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"a normalised frame needs a finite scale > 0, got {self.scale}")
        if len(self.center) != 3 or not np.all(np.isfinite(self.center)):
            raise ValueError(f"a normalised frame needs a finite 3-D centre, got {self.center}")

    @classmethod
    def of_points(cls, points: np.ndarray) -> NormalisedFrame:
        """The frame whose unit cube holds ``points`` (N, 3): their box centre and largest side."""
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise ValueError(f"expected a non-empty (N, 3) cloud, got shape {points.shape}")
        low, high = points.min(axis=0), points.max(axis=0)
        side = float((high - low).max())
        if side <= 0:
            raise ValueError("the cloud has zero extent: every point is the same")
        center = (low + high) / 2
        return cls(center=(float(center[0]), float(center[1]), float(center[2])), scale=side)

    def to_normalised(self, points_world: np.ndarray) -> np.ndarray:
        """World points (N, 3) in this frame, float32."""
        center = np.asarray(self.center, dtype=np.float64)
        return ((np.asarray(points_world, dtype=np.float64) - center) / self.scale).astype(
            np.float32
        )

    def to_world(self, points_normalised: np.ndarray) -> np.ndarray:
        """Normalised points (N, 3) back in the world frame, float32."""
        center = np.asarray(self.center, dtype=np.float64)
        return (np.asarray(points_normalised, dtype=np.float64) * self.scale + center).astype(
            np.float32
        )


def estimate_frame_from_partial(partial_world: np.ndarray, growth: float = 1.0) -> NormalisedFrame:
    """A normalised frame from the visible points only (no ground truth).

    The visible part's box is smaller than the object's and shifted toward the camera; its
    centre and largest side, the side grown by ``growth``, are a first estimate that
    :class:`~kdpe_gym.grasping.completion.completers.Completer` refines with the completion's own
    box.
    """
    frame = NormalisedFrame.of_points(partial_world)
    return NormalisedFrame(center=frame.center, scale=frame.scale * growth)
