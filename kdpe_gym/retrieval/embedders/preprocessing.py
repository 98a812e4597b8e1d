"""H×W×3 uint8 images to the float tensors the compact image tower reads.

Resizing is torch's antialiased bilinear interpolation of the whole image to a square (the
synthetic renders are square; a non-square image is squashed, not cropped, so no part of the
concept is cut away). Training and inference go through the same function, so the model never
sees a resize it was not trained with.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch.nn import functional as F


def check_image(image: np.ndarray, index: int) -> None:
    """Raise ``ValueError`` naming ``index`` unless ``image`` is an H×W×3 uint8 array."""
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        shape = getattr(image, "shape", type(image).__name__)
        raise ValueError(f"image {index}: expected an H×W×3 uint8 array, got {shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"image {index}: expected dtype uint8, got {image.dtype}")


def images_to_tensor(images: Sequence[np.ndarray], size: int) -> torch.Tensor:
    """``(n, 3, size, size)`` float32 in ``[0, 1]`` from H×W×3 uint8 images of any sizes."""
    if len(images) == 0:
        return torch.zeros((0, 3, size, size), dtype=torch.float32)
    resized = []
    for index, image in enumerate(images):
        check_image(image, index)
        x = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1)[None].float() / 255.0
        if x.shape[-2:] != (size, size):
            x = F.interpolate(x, size=(size, size), mode="bilinear", antialias=True)
        resized.append(x.clamp_(0.0, 1.0))
    return torch.cat(resized)
