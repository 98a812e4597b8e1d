"""Colour scales shared by the rerun recordings and the static pictures.

Both outputs must agree on which colour a score gets, so the README picture shows what the
viewer shows: :class:`ScoreScale` maps scores to a matplotlib colormap over a fixed range and
:func:`score_colors` returns RGBA bytes for rerun and floats for matplotlib from the same map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kdpe_gym.errors import InputError

CHOSEN_COLOR = np.array([255, 40, 40, 255], dtype=np.uint8)
"""The executed trajectory, drawn over the population in every view."""

NEUTRAL_COLOR = np.array([150, 150, 150, 255], dtype=np.uint8)
"""Population members when no score colours them (``--color-by none``)."""

GRIPPER_OPEN_COLOR = np.array([240, 240, 240, 255], dtype=np.uint8)
GRIPPER_CLOSED_COLOR = np.array([30, 30, 30, 255], dtype=np.uint8)

AXIS_COLORS = np.array([[230, 50, 50, 255], [50, 200, 50, 255], [60, 90, 240, 255]], np.uint8)
"""x, y, z axes of orientation frames (red, green, blue, as rerun and most viewers draw them)."""


@dataclass(frozen=True)
class ScoreScale:
    """How scores become colours: a colormap over ``[low, high]``, values clipped to it.

    Attributes:
        label: what the score is, for legends (``"log ρ (KDPE)"``).
        low: score mapped to the colormap's first colour.
        high: score mapped to its last colour.
        cmap: a matplotlib colormap name.
    """

    label: str
    low: float
    high: float
    cmap: str = "viridis"

    @classmethod
    def fit(cls, scores: np.ndarray, label: str, cmap: str = "viridis") -> ScoreScale:
        """The scale spanning ``scores`` (finite entries); a constant score maps to mid-range."""
        values = np.asarray(scores, dtype=np.float64).reshape(-1)
        finite = values[np.isfinite(values)]
        if finite.size == 0:
            raise InputError(f"no finite scores to build a colour scale for {label!r}")
        return cls(label=label, low=float(finite.min()), high=float(finite.max()), cmap=cmap)

    def normalize(self, scores: np.ndarray) -> np.ndarray:
        """Scores mapped to [0, 1] (0.5 everywhere when the range is empty)."""
        values = np.asarray(scores, dtype=np.float64)
        span = self.high - self.low
        if not np.isfinite(span) or span <= 0:
            return np.full(values.shape, 0.5)
        return np.clip((values - self.low) / span, 0.0, 1.0)

    def rgba_float(self, scores: np.ndarray) -> np.ndarray:
        """(..., 4) float RGBA in [0, 1] for matplotlib."""
        from matplotlib import colormaps

        if self.cmap not in colormaps:
            raise InputError(f"unknown colormap {self.cmap!r}; use a matplotlib colormap name")
        return np.asarray(colormaps[self.cmap](self.normalize(scores)), dtype=np.float64)

    def rgba_bytes(self, scores: np.ndarray) -> np.ndarray:
        """(..., 4) uint8 RGBA for rerun."""
        return np.round(self.rgba_float(scores) * 255).astype(np.uint8)

    def legend(self) -> str:
        """One line saying which colour means what."""
        return f"{self.label}: {self.cmap}, {self.low:.4g} (first colour) to {self.high:.4g} (last)"


def score_colors(scores: np.ndarray, scale: ScoreScale | None) -> np.ndarray:
    """(N, 4) uint8 colours of N scores on ``scale``; the neutral grey when ``scale`` is None."""
    values = np.asarray(scores).reshape(-1)
    if scale is None:
        return np.tile(NEUTRAL_COLOR, (values.shape[0], 1))
    return scale.rgba_bytes(values)


def gripper_colors(gripper: np.ndarray) -> np.ndarray:
    """(..., 4) uint8 colours of gripper commands in [-1, 1]: light when open, dark when closed.

    Intermediate commands blend linearly, so a closing gripper is visible along a trajectory.
    """
    closed = np.clip((np.asarray(gripper, dtype=np.float64) + 1.0) / 2.0, 0.0, 1.0)[..., None]
    blend = (1.0 - closed) * GRIPPER_OPEN_COLOR + closed * GRIPPER_CLOSED_COLOR
    return np.round(blend).astype(np.uint8)


def packed_rgba(colors: np.ndarray) -> np.ndarray:
    """uint8 (N, 4) RGBA as rerun stores them: one uint32 0xRRGGBBAA per colour."""
    c = np.asarray(colors, dtype=np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3]
