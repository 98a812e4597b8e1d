"""Read the image–caption pairs of the embedder-training set (``OUT/training_pairs``).

The training set is rendered by :func:`~kdpe_gym.retrieval.synthetic.generate_dataset` beside
the test dataset, from concepts that resemble no test concept, in the test split's contexts
(except the held-out ones) and training-only ones, so an embedder trained on it knows the
contexts but never sees a test concept. Each line of ``captions.jsonl`` is one pair.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.synthetic.generator import CAPTIONS, TRAINING_DIR


@dataclass(frozen=True)
class ImageCaptionPair:
    """One training image and its caption.

    Attributes:
        path: the image file (PNG, ``image_size``² RGB).
        caption: a wording of the context's label with each ``*`` replaced by a description of
            its concept ("a red toy robot with a blue antenna wearing a helmet"); drawn per
            image (``synthetic.captions``).
        concepts: names of the concepts in the image (training concepts only).
        context: the context's label with ``*``s ("* wearing a helmet").
        kind: the context's kind.
        scene: the scene the image was rendered from: images of one scene are positives of
            each other, whatever their captions.
        flippable: whether a horizontal flip keeps the caption true.
    """

    path: Path
    caption: str
    concepts: tuple[str, ...]
    context: str
    kind: str
    scene: int
    flippable: bool


def load_training_pairs(root: str | os.PathLike[str]) -> tuple[ImageCaptionPair, ...]:
    """The training pairs of a generated dataset root, in file order.

    Raises:
        MissingInputError: ``root`` has no ``training_pairs/captions.jsonl`` (generate it with
            ``kdpe-gym retrieval-data --out ROOT``, training pairs are on by default).
        InputError: a line is malformed or names a missing image.
    """
    folder = Path(root) / TRAINING_DIR
    captions = folder / CAPTIONS
    if not captions.is_file():
        raise MissingInputError(
            f"{captions} does not exist: generate the dataset with `kdpe-gym retrieval-data "
            f"--out {root}` (with --training-pairs > 0)"
        )
    pairs = []
    for number, line in enumerate(captions.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            pair = ImageCaptionPair(
                path=Path(root) / record["file"],
                caption=str(record["caption"]),
                concepts=tuple(record["concepts"]),
                context=str(record["context"]),
                kind=str(record["kind"]),
                scene=int(record["scene"]),
                flippable=bool(record["flippable"]),
            )
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"{captions} line {number}: malformed pair ({exc}); a dataset from an older "
                "release lacks 'scene'/'flippable': regenerate it with `kdpe-gym retrieval-data`"
            ) from exc
        if not pair.path.is_file():
            raise InputError(f"{captions} line {number}: image {pair.path} is missing")
        pairs.append(pair)
    return tuple(pairs)
