"""The thesis' three evaluation splits, as a pure function of (object set, model index, view index).

Models
    Within each family, the models are taken in the set's order and every fourth one (index in
    the family ≡ 3 mod 4) is **held out**: exactly 25 % of every family whose size is a multiple
    of four (the procedural set: 8 of 32 per family), ⌊n/4⌋ of a family of n in general.
Views
    A view is the orientation the object is dropped in (it then settles; the camera is fixed
    relative to where it comes to rest). Views are ZYX Euler angles ``R = Rz(yaw) Ry(pitch)
    Rx(roll)`` on a lattice about all three axes: view ``v`` in ``0 … 255`` (training views) has
    roll = 45°·(v mod 8), pitch = 45°·(⌊v/8⌋ mod 4), yaw = 45°·⌊v/32⌋; view ``256 + v``
    (holdout views) is the same lattice shifted by 22.5° on all three angles. No holdout
    orientation equals a training one (their pitches differ from every training pitch and from
    π minus it, and the holdout lattice has no gimbal-locked pitch); the closest pair is more
    than 20° apart (tested).
Splits
    ``"train"``: training models × training views; ``"holdout_views"``: training models ×
    holdout views; ``"holdout_models"``: holdout models × all 512 views.
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np

from kdpe_gym.grasping.objects import ObjectSet, object_set

Split = Literal["train", "holdout_views", "holdout_models"]
SPLITS: tuple[Split, ...] = ("train", "holdout_views", "holdout_models")
"""The split names, in the thesis' order."""

TRAIN_VIEWS = 256
"""Training views ``0 … 255``; holdout views are ``256 … 511``."""

NUM_VIEWS = 2 * TRAIN_VIEWS
"""All views."""

_STEP = np.pi / 4


def check_split(split: str) -> Split:
    """``split`` if it is one of :data:`SPLITS`, else ``ValueError`` naming them."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}; got {split!r}")
    return split  # type: ignore[return-value]


def is_holdout_model(objects: str | ObjectSet, model_index: int) -> bool:
    """Whether model ``model_index`` of the set is held out (every 4th of its family)."""
    return object_set(objects).model_info(model_index).index_in_family % 4 == 3


def is_holdout_view(view_index: int) -> bool:
    """Whether view ``view_index`` (0 … 511) is a holdout orientation."""
    if not 0 <= int(view_index) < NUM_VIEWS:
        raise IndexError(f"view index {view_index} out of range 0..{NUM_VIEWS - 1}")
    return int(view_index) >= TRAIN_VIEWS


def split_of(objects: str | ObjectSet, model_index: int, view_index: int) -> Split:
    """The split that (model, view) belongs to; a pure function of its arguments."""
    if is_holdout_model(objects, model_index):
        is_holdout_view(view_index)  # range check
        return "holdout_models"
    return "holdout_views" if is_holdout_view(view_index) else "train"


def view_euler(view_index: int) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians of view ``view_index`` (see the module docstring)."""
    holdout = is_holdout_view(view_index)
    v = int(view_index) % TRAIN_VIEWS
    offset = _STEP / 2 if holdout else 0.0
    roll = _STEP * (v % 8) + offset
    pitch = _STEP * ((v // 8) % 4) + offset
    yaw = _STEP * (v // 32) + offset
    return (roll, pitch, yaw)


def view_rotation(view_index: int) -> np.ndarray:
    """The 3×3 world-from-object rotation the object is dropped in for view ``view_index``."""
    roll, pitch, yaw = view_euler(view_index)
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@functools.lru_cache(maxsize=32)
def _split_members(objs: ObjectSet, split: Split) -> tuple[tuple[int, ...], tuple[int, ...]]:
    holdout = tuple(m.index for m in objs.models if m.index_in_family % 4 == 3)
    train = tuple(m.index for m in objs.models if m.index_in_family % 4 != 3)
    if split == "train":
        return train, tuple(range(TRAIN_VIEWS))
    if split == "holdout_views":
        return train, tuple(range(TRAIN_VIEWS, NUM_VIEWS))
    return holdout, tuple(range(NUM_VIEWS))


def split_members(objects: str | ObjectSet, split: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(model indices, view indices) of a split: every pair of the two is in the split."""
    return _split_members(object_set(objects), check_split(split))


def sample_episode(objects: str | ObjectSet, split: str, seed: int) -> tuple[int, int]:
    """The (model index, view index) that ``reset(seed=seed)`` shows in ``split``.

    A pure function of the set, the split and the seed: a model uniformly among the split's
    models, then a view uniformly among its views, from ``numpy.random.default_rng(seed)``.
    """
    models, views = split_members(objects, split)
    if not models:
        raise ValueError(
            f"split {split!r} of object set {object_set(objects).name!r} has no models "
            "(a family needs at least 4 models to hold one out)"
        )
    rng = np.random.default_rng(int(seed))
    model = models[int(rng.integers(len(models)))]
    view = views[int(rng.integers(len(views)))]
    return model, view
