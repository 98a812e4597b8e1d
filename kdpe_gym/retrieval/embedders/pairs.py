"""The synthetic training split's image–caption pairs, decoded at the embedder's input size.

``kdpe-gym retrieval-data`` writes, beside a dataset, a pre-training set of other concepts in
the known contexts (:func:`kdpe_gym.retrieval.synthetic.load_training_pairs` reads it).
The embedder trains on those pairs only, so no test concept is ever seen in training. Images
are resized here once, with the same function the embedder applies at inference, and kept in
memory as uint8. Pairs showing the same concepts in the same context form one group (positives
of each other, whatever the camera or the caption's wording).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.embedders.preprocessing import images_to_tensor
from kdpe_gym.retrieval.embedders.training import CaptionedImages


def load_caption_pairs(root: Path, image_size: int, progress: bool = True) -> CaptionedImages:
    """The training pairs of the synthetic dataset folder ``root``, images at ``image_size``²."""
    from kdpe_gym.retrieval.datasets import load_image
    from kdpe_gym.retrieval.synthetic import load_training_pairs

    root = Path(root)
    if not root.exists():
        raise MissingInputError(
            f"dataset folder {root} does not exist; generate it with "
            f"`kdpe-gym retrieval-data --out {root}`"
        )
    pairs = load_training_pairs(root)
    if len(pairs) < 2:
        raise InputError(
            f"{root} has {len(pairs)} training pairs; regenerate it with training pairs enabled"
        )
    images: list[np.ndarray] = []
    for pair in tqdm(pairs, desc="load pairs", disable=not progress):
        small = images_to_tensor([load_image(pair.path)], image_size)[0]
        images.append((small.permute(1, 2, 0) * 255).round().to(torch.uint8).numpy())
    scenes = {
        key: number
        for number, key in enumerate(dict.fromkeys((p.concepts, p.context) for p in pairs))
    }
    return CaptionedImages(
        images=images,
        captions=[pair.caption for pair in pairs],
        source=str(root.resolve()),
        groups=[scenes[(pair.concepts, pair.context)] for pair in pairs],
        flippable=[pair.flippable for pair in pairs],
    )
