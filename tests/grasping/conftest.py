"""Fixtures of the grasping env tests: an in-memory set of plain boxes for physics checks."""

from __future__ import annotations

import numpy as np
import pytest

from kdpe_gym.grasping.objects import ObjectSet, box_model

BOX_SIZE = (0.05, 0.08, 0.12)
"""Narrow side 5 cm (x), wide side 8 cm (y), 12 cm tall (z) when dropped in view 0."""


def hand_rotation(approach, closing) -> np.ndarray:
    """World-from-hand rotation with columns approach, closing, approach × closing."""
    a, c = np.asarray(approach, dtype=float), np.asarray(closing, dtype=float)
    return np.stack([a, c, np.cross(a, c)], axis=1)


DOWN_CLOSING_X = hand_rotation((0.0, 0.0, -1.0), (1.0, 0.0, 0.0))
"""A top-down hand (approach −z) closing along world x."""


def object_pixels(rgb: np.ndarray) -> np.ndarray:
    """Where an (…, H, W, 3) uint8 image shows the object's orange (``rgba 0.85 0.45 0.2``), as a
    boolean (…, H, W) mask; the table is greyish brown, the hand black, grey and green."""
    r, g, b = (rgb[..., k].astype(np.int16) for k in range(3))
    return (r > 120) & (r > g + 40) & (g > b + 15)


@pytest.fixture(scope="session")
def box_set() -> ObjectSet:
    """Four identical 5 × 8 × 12 cm boxes (600 kg/m³) of one family; model 0 is a training one."""
    return ObjectSet.from_models(
        "boxes", [box_model(BOX_SIZE, density=600.0, name=f"box{i}") for i in range(4)]
    )
