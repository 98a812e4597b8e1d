"""Rendition contexts as image filters (grayscale, sketch, blur, posterise…), with scikit-image.

Every filter maps an H×W×3 uint8 image to another, deterministically (no randomness).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from skimage import color, exposure, feature, filters, transform


def _to_uint8(image: np.ndarray) -> np.ndarray:
    return np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)


def _gray3(image: np.ndarray) -> np.ndarray:
    gray = color.rgb2gray(image)
    return np.repeat(gray[..., None], 3, axis=2)


def _sketch(image: np.ndarray) -> np.ndarray:
    edges = feature.canny(color.rgb2gray(image), sigma=1.2)
    paper = np.where(edges, 0.1, 0.97)
    return np.repeat(paper[..., None], 3, axis=2)


def _blur(image: np.ndarray) -> np.ndarray:
    return filters.gaussian(
        image.astype(np.float64) / 255.0, sigma=max(image.shape[0] / 70, 1.5), channel_axis=-1
    )


def _posterise(image: np.ndarray) -> np.ndarray:
    levels = 3
    return np.floor(image.astype(np.float64) / 256.0 * levels) / (levels - 1)


def _pixelate(image: np.ndarray) -> np.ndarray:
    size = image.shape[0]
    small = transform.resize(image, (size // 14, size // 14), order=0, anti_aliasing=False)
    return transform.resize(small, (size, size), order=0, anti_aliasing=False)


def _sepia(image: np.ndarray) -> np.ndarray:
    matrix = np.array([[0.393, 0.769, 0.189], [0.349, 0.686, 0.168], [0.272, 0.534, 0.131]])
    return np.clip(image.astype(np.float64) / 255.0 @ matrix.T, 0.0, 1.0)


def _cartoon(image: np.ndarray) -> np.ndarray:
    flat = _posterise(image)
    edges = filters.sobel(color.rgb2gray(image)) > 0.06
    flat[edges] = 0.0
    return flat


def _red_tint(image: np.ndarray) -> np.ndarray:
    return np.clip(
        image.astype(np.float64) / 255.0 * np.array([1.0, 0.55, 0.55]) + np.array([0.2, 0.0, 0.0]),
        0,
        1,
    )


FILTERS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "grayscale": lambda image: _gray3(image),
    "sketch": _sketch,
    "blur": _blur,
    "posterise": _posterise,
    "invert": lambda image: 1.0 - image.astype(np.float64) / 255.0,
    "pixelate": _pixelate,
    "sepia": _sepia,
    "contrast": lambda image: exposure.rescale_intensity(
        image.astype(np.float64) / 255.0, in_range=(0.25, 0.75), out_range=(0.0, 1.0)
    ),
    "red_tint": _red_tint,
    "mirror": lambda image: image[:, ::-1].astype(np.float64) / 255.0,
    "cartoon": _cartoon,
}
"""Rendition filters by name; each returns floats in [0, 1] that :func:`apply` quantises."""


def apply(name: str, image: np.ndarray) -> np.ndarray:
    """Apply filter ``name`` to an H×W×3 uint8 image, giving H×W×3 uint8."""
    if name not in FILTERS:
        raise ValueError(f"unknown rendition {name!r}; use one of {', '.join(FILTERS)}")
    return _to_uint8(np.asarray(FILTERS[name](image), dtype=np.float64))
