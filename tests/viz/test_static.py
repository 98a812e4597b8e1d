"""The static pictures: non-empty PNGs whose coloured pixels change with the scores."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from kdpe_gym.errors import InputError
from kdpe_gym.viz import Panel, decision_png, grasp_png, score_population
from tests.viz.populations import two_mode_view


def _coloured(path) -> np.ndarray:
    """Pixels that are neither white, grey nor black (the population's colours)."""
    image = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return image[(image.max(axis=2) - image.min(axis=2)) > 40]


def test_decision_png_colours_follow_the_scores(tmp_path):
    view = two_mode_view(n=9, index=4)
    scores = score_population(view, "kdpe")
    cloud = (
        np.random.default_rng(0).uniform([-0.2, -0.2, 0.8], [0.2, 0.2, 1.0], (500, 3)),
        np.full((500, 3), 120, np.uint8),
    )
    eef = np.array([[0.0, 0.0, 1.05], [0.0, 0.0, 1.0]])
    a = decision_png(tmp_path / "a.png", view, [Panel("kdpe", scores, 4)], cloud, eef)
    b = decision_png(tmp_path / "b.png", view, [Panel("kdpe", -scores, 4)], cloud, eef)
    ca, cb = _coloured(a), _coloured(b)
    assert len(ca) > 500 and len(cb) > 500
    assert Image.open(a).size == Image.open(b).size
    # reversed scores swap yellow and purple: the colour histograms differ
    hist = lambda c: np.histogramdd(c, bins=4, range=[(0, 256)] * 3)[0]  # noqa: E731
    assert np.abs(hist(ca) - hist(cb)).sum() > 0.05 * len(ca)
    two = decision_png(
        tmp_path / "two.png", view, [Panel("a", scores, 4), Panel("b", None, 0)], cloud, eef
    )
    assert Image.open(two).size[0] > Image.open(a).size[0]
    with pytest.raises(InputError):
        decision_png(tmp_path / "none.png", view, [])


def test_grasp_png(tmp_path):
    rng = np.random.default_rng(1)
    partial = rng.normal(0, 0.03, (300, 3))
    completed = rng.normal(0, 0.03, (600, 3))
    path = grasp_png(
        tmp_path / "g.png",
        partial=partial,
        completed=completed,
        confidence=rng.uniform(size=600),
        grasp_positions=np.zeros((2, 3)),
        grasp_rotations=np.tile(np.eye(3), (2, 1, 1)),
        grasp_scores=np.array([0.2, 0.8]),
        chosen=1,
    )
    assert path.stat().st_size > 10_000
    assert len(_coloured(path)) > 100
    with pytest.raises(InputError):
        grasp_png(tmp_path / "empty.png")
