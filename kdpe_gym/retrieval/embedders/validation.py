"""Validation of an embedder during training: retrieval on another dataset's test split.

The learning curve of an embedder is the retrieval it enables, not its training loss. A
validation set is the test split of a dataset generated with another seed (other concepts;
``kdpe-gym retrieval-data --seed 1 --training-pairs 0 --out VAL``); :func:`load_validation_set`
decodes it once at the model's input size and :func:`validation_scores` ranks its pool for
three probes, the corners of the thesis' comparison:

- ``text``: the query with each ``*`` replaced by the concept's discriminative description;
- ``image``: the mean of the first ``shots`` support embeddings of the query's concepts;
- ``context``: the query's context alone (its text without the ``*``s; α = 1 of the probe).

``score`` (what ``train-embedder`` keeps the best model by) is the mean of the three mAPs.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F
from tqdm.auto import tqdm

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.datasets import load_conconchi, load_image
from kdpe_gym.retrieval.embedders.model import CompactDualEncoder
from kdpe_gym.retrieval.embedders.preprocessing import images_to_tensor
from kdpe_gym.retrieval.embedders.tokenizer import PLACEHOLDER, PromptTokenizer
from kdpe_gym.retrieval.metrics import query_metrics


@dataclass(frozen=True)
class ValidationSet:
    """A decoded validation split.

    Attributes:
        pool: ``(n, 3, S, S)`` uint8 pool images at the model's input size.
        support: ``(concepts, shots, 3, S, S)`` uint8 support images.
        described: per query, its text with the discriminative descriptions in.
        contexts: per query, its context text.
        concept_ids: per query, its concepts.
        ground_truth: per query, its pool indices.
        source: the dataset folder.
    """

    pool: torch.Tensor
    support: torch.Tensor
    described: tuple[str, ...]
    contexts: tuple[str, ...]
    concept_ids: tuple[tuple[int, ...], ...]
    ground_truth: tuple[tuple[int, ...], ...]
    source: str


def _tidy(text: str) -> str:
    return re.sub(r"\s+", " ", text).strip()


def load_validation_set(
    root: str | os.PathLike[str], image_size: int, shots: int = 5, progress: bool = True
) -> ValidationSet:
    """The test split of the dataset at ``root``, decoded at ``image_size``².

    Raises:
        MissingInputError / InputError: ``root`` is not a readable ConCon-Chi-layout dataset,
            or a concept has fewer than ``shots`` support images.
    """
    dataset = load_conconchi(root)
    if shots < 1:
        raise InputError(f"shots must be >= 1, got {shots}")

    def decode(paths: list[Path], description: str) -> torch.Tensor:
        chunks = []
        for start in tqdm(range(0, len(paths), 256), desc=description, disable=not progress):
            images = [load_image(path) for path in paths[start : start + 256]]
            chunks.append((images_to_tensor(images, image_size) * 255).round().to(torch.uint8))
        return torch.cat(chunks)

    pool = decode(list(dataset.pool_paths), "validation pool")
    support_paths = []
    for concept in dataset.concepts:
        paths = dataset.support_paths(concept.id)
        if len(paths) < shots:
            raise InputError(
                f"{root}: concept {concept.name} has {len(paths)} support images, fewer than "
                f"the {shots} validation shots"
            )
        support_paths.extend(paths[:shots])
    support = decode(support_paths, "validation support").reshape(
        len(dataset.concepts), shots, 3, image_size, image_size
    )
    described, contexts = [], []
    for query in dataset.queries:
        text = query.text
        for concept_id in query.concept_ids:
            text = text.replace(PLACEHOLDER, dataset.concepts[concept_id].discriminative, 1)
        described.append(_tidy(text))
        contexts.append(_tidy(query.text.replace(PLACEHOLDER, " ")))
    return ValidationSet(
        pool=pool,
        support=support,
        described=tuple(described),
        contexts=tuple(contexts),
        concept_ids=tuple(q.concept_ids for q in dataset.queries),
        ground_truth=tuple(q.ground_truth for q in dataset.queries),
        source=str(Path(root).resolve()),
    )


def _images(model: CompactDualEncoder, images: torch.Tensor) -> torch.Tensor:
    parts = [
        model.encode_images(images[i : i + 256].float() / 255.0) for i in range(0, len(images), 256)
    ]
    return torch.cat(parts)


def _texts(model: CompactDualEncoder, texts: tuple[str, ...]) -> torch.Tensor:
    tokens = PromptTokenizer(model.config.context_length).tokenize(list(texts))
    return torch.cat(
        [model.encode_token_ids(tokens[i : i + 256]) for i in range(0, len(tokens), 256)]
    )


def validation_scores(model: CompactDualEncoder, data: ValidationSet) -> dict[str, float]:
    """mAP of the ``text``, ``image`` and ``context`` probes on ``data`` and their mean
    (``score``); call in eval mode under ``torch.no_grad()``."""
    pool = _images(model, data.pool)
    support = _images(model, data.support.flatten(0, 1)).reshape(*data.support.shape[:2], -1)
    prototypes = F.normalize(support.mean(dim=1), dim=-1)
    probes = {
        "text": _texts(model, data.described),
        "image": torch.stack(
            [F.normalize(prototypes[list(ids)].mean(dim=0), dim=-1) for ids in data.concept_ids]
        ),
        "context": _texts(model, data.contexts),
    }
    scores: dict[str, float] = {}
    for name, queries in probes.items():
        ranked = (queries @ pool.T).double().numpy()
        aps = [
            query_metrics(row, truth)["AP"]
            for row, truth in zip(ranked, data.ground_truth, strict=True)
        ]
        scores[f"mAP_{name}"] = float(np.mean(aps))
    scores["score"] = float(np.mean([scores[f"mAP_{name}"] for name in probes]))
    return scores
