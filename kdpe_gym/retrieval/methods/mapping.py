"""Mapping networks: an image (or a set of images) to a pseudo-token, trained once.

Three zero-shot personalization methods of the thesis' Table 7.2 turn a concept's support
images into a token of the text tower's input space with a network trained *once*, on the
pre-training images, never on the evaluation concepts:

- **Pic2Word** (Saito et al. 2023): a network ``φ`` maps one image embedding to a token;
  trained so that the text embedding of "a photo of ``φ(x)``" retrieves the image ``x`` among
  the batch (symmetric contrastive loss). A concept's token is the mean of ``φ`` over its k
  support images.
- **SEARLE** (Baldrati et al. 2023): the same map, with SEARLE's word-likeness regulariser: the
  pseudo-word prompt's text embedding is pulled towards that of the prompt with a real word in
  its place, the word a zero-shot classification of the image picks from a vocabulary of
  class phrases (SEARLE takes it from GPT-written phrases; here the class phrases are given).
  SEARLE distils its map from per-image optimised tokens; here it is trained with Pic2Word's
  contrastive objective plus the regulariser, which is what the two share.
- **PALAVRA** (Cohen et al. 2022): a set network (Deep Sets: an MLP per image, a mean, an MLP)
  maps the k support embeddings of one concept to a token, trained so that "a photo of
  ``f(S)``" retrieves other images of the same concept; each concept's token is then refined on
  its own k support images (:func:`refine_token`), contrasted with the sentence of its coarse
  class.

Training reads the pre-training pairs of a synthetic dataset (``retrieval-data``), embeds their
single-concept images once with the frozen embedder and trains the small map (the text tower
is run, frozen, with the token inserted). Everything is seeded: batches and set draws come
from generators seeded by ``(seed, step)``, the weights from ``seed``; the global RNG is not
touched. A mapping folder holds ``mapping.safetensors`` and ``mapping.json`` (settings, the
embedder it was trained for, the loss curve).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.embedders.protocol import Embedder

STYLES: tuple[str, ...] = ("pic2word", "searle", "palavra")
WEIGHTS_FILE = "mapping.safetensors"
DESCRIPTION_FILE = "mapping.json"
MAPPINGS_DIR = "mappings"
"""Default home of an embedder's mappings: ``EMBEDDER/mappings/<style>``."""


@dataclass(frozen=True)
class MappingConfig:
    """How a mapping network is built and trained.

    Attributes:
        style: ``pic2word``, ``searle`` or ``palavra``.
        hidden: width of the hidden layers.
        steps: optimizer steps.
        batch_size: images (Pic2Word, SEARLE) or concept sets (PALAVRA) per step.
        lr: AdamW learning rate (cosine-decayed to 0 after 5 % warm-up).
        temperature: softmax temperature of the contrastive loss.
        regularizer_weight: weight of SEARLE's word-likeness term (0 for the others).
        max_shots: largest set PALAVRA trains on (sets of 1…max_shots images).
        template: the prompt the token is trained in.
        class_phrases: SEARLE's vocabulary of real class phrases (empty: the synthetic
            categories' coarse descriptions).
        seed: seed of the weights and of every batch draw.
    """

    style: str
    hidden: int = 512
    steps: int = 1000
    batch_size: int = 128
    lr: float = 1e-3
    temperature: float = 0.05
    regularizer_weight: float = 0.0
    max_shots: int = 5
    template: str = "a photo of *"
    class_phrases: tuple[str, ...] = field(default_factory=tuple)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.style not in STYLES:
            raise InputError(f"unknown mapping style {self.style!r}; choose one of {STYLES}")
        if min(self.hidden, self.steps, self.batch_size, self.max_shots) < 1:
            raise InputError(f"hidden, steps, batch_size and max_shots must be >= 1: {self}")
        if self.batch_size < 2:
            raise InputError("batch_size must be >= 2 (contrastive negatives)")
        if self.lr <= 0 or self.temperature <= 0 or self.regularizer_weight < 0:
            raise InputError(f"bad mapping settings: {self}")
        if self.template.count("*") != 1:
            raise InputError(f"the template needs exactly one '*': {self.template!r}")

    @classmethod
    def for_style(cls, style: str, **changes) -> MappingConfig:
        """The package's settings for ``style`` (SEARLE: regulariser weight 0.5)."""
        defaults = {"regularizer_weight": 0.5} if style == "searle" else {}
        return cls(style=style, **{**defaults, **changes})


class TokenMapper(nn.Module):
    """Deep Sets map from ``(batch, n, embed_dim)`` image embeddings to ``(batch, token_width)``
    tokens of norm ``scale`` (the mean norm of the vocabulary's embeddings)."""

    def __init__(self, embed_dim: int, token_width: int, hidden: int, scale: float) -> None:
        super().__init__()
        self.per_image = nn.Sequential(
            nn.Linear(embed_dim, hidden), nn.GELU(), nn.Linear(hidden, hidden), nn.GELU()
        )
        self.head = nn.Sequential(
            nn.Linear(hidden, hidden), nn.GELU(), nn.Linear(hidden, token_width)
        )
        self.register_buffer("scale", torch.tensor(float(scale)))

    def forward(self, embeddings: torch.Tensor) -> torch.Tensor:
        if embeddings.ndim == 2:
            embeddings = embeddings[:, None, :]
        pooled = self.per_image(embeddings).mean(dim=1)
        return self.scale * F.normalize(self.head(pooled), dim=-1)


@dataclass(frozen=True)
class TrainedMapping:
    """A loaded mapping: its network and settings."""

    network: TokenMapper
    config: MappingConfig
    description: dict


def default_mapping_dir(embedder_spec: str, style: str) -> Path:
    """``EMBEDDER/mappings/<style>`` for a checkpoint folder spec."""
    return Path(embedder_spec) / MAPPINGS_DIR / style


def _vocabulary_scale(embedder: Embedder) -> float:
    table = embedder.token_embedding_table().detach().float().cpu()
    return float(table[embedder.vocabulary_ids()].norm(dim=1).mean())


def prompt_embeddings(embedder: Embedder, template: str, tokens: torch.Tensor) -> torch.Tensor:
    """Differentiable text embeddings of ``template`` with its ``*`` replaced by each token."""
    tokenizer = embedder.tokenizer
    ids = tokenizer.tokenize([template])
    slot = (ids[0] == tokenizer.placeholder_id).nonzero().flatten()
    if len(slot) != 1:
        raise InputError(f"template {template!r} must keep exactly one '*' after tokenizing")
    table = embedder.token_embedding_table().detach()
    base = table[ids.to(table.device)][0]
    count = tokens.shape[0]
    edited = base[None].repeat(count, 1, 1)
    mask = torch.zeros(base.shape[0], dtype=torch.bool, device=base.device)
    mask[slot] = True
    edited = torch.where(mask[None, :, None], tokens.to(base)[:, None, :], edited)
    return embedder.encode_token_embeddings(ids.repeat(count, 1), edited)


def _batch_generator(seed: int, step: int) -> torch.Generator:
    state = np.random.SeedSequence([seed, step, 7]).generate_state(2, dtype=np.uint32)
    return torch.Generator().manual_seed(int(state[0]) << 32 | int(state[1]))


def _class_phrases(config: MappingConfig) -> tuple[str, ...]:
    if config.class_phrases:
        return config.class_phrases
    from kdpe_gym.retrieval.synthetic.concepts import CATEGORIES

    return (*(f"a toy {category.name}" for category in CATEGORIES), "a toy")


def _schedule(step: int, steps: int) -> float:
    warmup = max(1, steps // 20)
    if step < warmup:
        return (step + 1) / warmup
    return 0.5 * (1.0 + float(np.cos(np.pi * (step - warmup) / max(1, steps - warmup))))


def train_mapping(
    embedder: Embedder,
    embeddings: torch.Tensor,
    concepts: Sequence[int],
    groups: Sequence[int],
    config: MappingConfig,
    out: str | os.PathLike[str],
    *,
    embedder_spec: str = "",
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Train a mapping network and write its folder ``out``.

    Args:
        embedder: the frozen embedder the tokens are for.
        embeddings: ``(n, embed_dim)`` L2-normalised embeddings of single-concept pre-training
            images.
        concepts: per image, an id of its concept (PALAVRA's sets are drawn per concept).
        groups: per image, its scene: images of one scene are positives of each other.
        config: the settings.
        out: the folder to write (refused if it holds a mapping, unless ``overwrite``).
        embedder_spec: recorded in the description (which embedder the map belongs to).
        overwrite: replace an existing mapping.
        progress: show a bar.
    """
    out = Path(out)
    if (out / DESCRIPTION_FILE).exists() and not overwrite:
        raise InputError(f"{out} already holds a mapping; pass --overwrite to replace it")
    if embeddings.ndim != 2 or len(embeddings) != len(concepts) or len(concepts) != len(groups):
        raise InputError("embeddings, concepts and groups must describe the same images")
    if len(embeddings) < config.batch_size:
        raise InputError(
            f"{len(embeddings)} pre-training images, fewer than the batch of {config.batch_size}"
        )
    embeddings = embeddings.detach().float().cpu()
    concept_ids = torch.as_tensor(list(concepts), dtype=torch.long)
    group_ids = torch.as_tensor(list(groups), dtype=torch.long)
    by_concept: dict[int, torch.Tensor] = {}
    for concept in torch.unique(concept_ids).tolist():
        by_concept[int(concept)] = (concept_ids == concept).nonzero().flatten()
    usable = [c for c, rows in by_concept.items() if len(rows) >= 2]
    if config.style == "palavra" and len(usable) < config.batch_size:
        raise InputError(
            f"PALAVRA needs {config.batch_size} concepts with two images or more; the data has "
            f"{len(usable)}: lower --batch-size or generate more pre-training pairs"
        )
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        network = TokenMapper(
            embeddings.shape[1], embedder.token_embedding_table().shape[1], config.hidden,
            _vocabulary_scale(embedder),
        )  # fmt: skip
    optimizer = torch.optim.AdamW(network.parameters(), lr=config.lr, weight_decay=0.01)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: _schedule(step, config.steps)
    )
    phrase_embeddings = None
    if config.regularizer_weight > 0:
        phrases = _class_phrases(config)
        with torch.no_grad():
            phrase_embeddings = embedder.encode_texts(
                [config.template.replace("*", phrase) for phrase in phrases]
            )
            classes = (embeddings @ phrase_embeddings.T).argmax(dim=1)
    losses: list[float] = []
    started = time.perf_counter()
    bar = tqdm(range(config.steps), desc=f"train-mapping {config.style}", disable=not progress)
    network.train()
    for step in bar:
        generator = _batch_generator(config.seed, step)
        if config.style == "palavra":
            picked = torch.randperm(len(usable), generator=generator)[: config.batch_size]
            sets, targets = [], []
            size = int(torch.randint(1, config.max_shots + 1, (1,), generator=generator))
            for index in picked.tolist():
                rows = by_concept[usable[index]]
                order = rows[torch.randperm(len(rows), generator=generator)]
                members = order[1 : 1 + size]
                if len(members) < size:
                    members = members[torch.randint(len(members), (size,), generator=generator)]
                sets.append(embeddings[members])
                targets.append(embeddings[order[0]])
            tokens = network(torch.stack(sets))
            images = torch.stack(targets)
            positives = torch.eye(len(images), dtype=torch.bool)
        else:
            batch = torch.randperm(len(embeddings), generator=generator)[: config.batch_size]
            images = embeddings[batch]
            tokens = network(images)
            positives = group_ids[batch][:, None] == group_ids[batch][None, :]
        texts = prompt_embeddings(embedder, config.template, tokens)
        logits = texts @ images.T / config.temperature
        target = positives.float() / positives.float().sum(dim=1, keepdim=True)
        loss = 0.5 * (F.cross_entropy(logits, target) + F.cross_entropy(logits.T, target))
        if phrase_embeddings is not None:
            anchors = phrase_embeddings[classes[batch]]
            loss = loss + config.regularizer_weight * (1.0 - (texts * anchors).sum(-1)).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        losses.append(float(loss.detach()))
        bar.set_postfix(loss=f"{losses[-1]:.3f}")
    bar.close()
    network.eval()
    description = {
        "format": 1,
        "config": asdict(config),
        "embedder": embedder_spec,
        "images": len(embeddings),
        "concepts": len(by_concept),
        "loss_first": losses[0],
        "loss_last": losses[-1],
        "losses_every_50": losses[::50],
        "wall_s": round(time.perf_counter() - started, 2),
        "torch": torch.__version__,
    }
    _save(out, network, description)
    return out


def pretraining_embeddings(
    embedder: Embedder, root: Path, progress: bool = True
) -> tuple[torch.Tensor, list[int], list[int]]:
    """Embeddings, concept ids and scene ids of the single-concept pre-training images of the
    synthetic dataset at ``root`` (``retrieval-data``'s ``training_pairs/``)."""
    from kdpe_gym.retrieval.datasets import load_image
    from kdpe_gym.retrieval.synthetic import load_training_pairs

    pairs = [pair for pair in load_training_pairs(root) if len(pair.concepts) == 1]
    if len(pairs) < 2:
        raise InputError(f"{root} has {len(pairs)} single-concept training pairs; generate more")
    concept_index: dict[str, int] = {}
    scene_index: dict[tuple[str, str], int] = {}
    concepts, groups, chunks = [], [], []
    for pair in pairs:
        concepts.append(concept_index.setdefault(pair.concepts[0], len(concept_index)))
        key = (pair.concepts[0], pair.context)
        groups.append(scene_index.setdefault(key, len(scene_index)))
    for start in tqdm(range(0, len(pairs), 256), desc="embed pre-training", disable=not progress):
        images = [load_image(pair.path) for pair in pairs[start : start + 256]]
        chunks.append(embedder.encode_images(images))
    return torch.cat(chunks), concepts, groups


def _save(out: Path, network: TokenMapper, description: dict) -> None:
    from safetensors.torch import save_file

    out.mkdir(parents=True, exist_ok=True)
    weights = out / f".{WEIGHTS_FILE}.tmp"
    save_file({k: v.contiguous() for k, v in network.state_dict().items()}, str(weights))
    os.replace(weights, out / WEIGHTS_FILE)
    text = out / f".{DESCRIPTION_FILE}.tmp"
    text.write_text(json.dumps(description, indent=1) + "\n")
    os.replace(text, out / DESCRIPTION_FILE)


def load_mapping(folder: str | os.PathLike[str], embedder: Embedder) -> TrainedMapping:
    """The mapping in ``folder`` (written by :func:`train_mapping`) for ``embedder``.

    Raises:
        MissingInputError: no mapping there (train one with ``kdpe-gym train-mapping``).
        InputError: the mapping's sizes do not fit ``embedder``.
    """
    from safetensors.torch import load_file

    folder = Path(folder)
    if not (folder / DESCRIPTION_FILE).is_file():
        raise MissingInputError(
            f"{folder} holds no mapping network; train one with `kdpe-gym train-mapping "
            f"--embedder EMBEDDER --data DATA --style STYLE` (it writes EMBEDDER/mappings/STYLE)"
        )
    description = json.loads((folder / DESCRIPTION_FILE).read_text())
    values = dict(description["config"])
    values["class_phrases"] = tuple(values.get("class_phrases", ()))
    config = MappingConfig(**values)
    weights = load_file(str(folder / WEIGHTS_FILE))
    embed_dim = weights["per_image.0.weight"].shape[1]
    width = weights["head.2.weight"].shape[0]
    if embed_dim != embedder.embed_dim or width != embedder.token_embedding_table().shape[1]:
        raise InputError(
            f"{folder} maps {embed_dim}-d images to {width}-d tokens, but the embedder has "
            f"{embedder.embed_dim}-d images and {embedder.token_embedding_table().shape[1]}-d "
            "tokens: train a mapping for this embedder"
        )
    network = TokenMapper(embed_dim, width, config.hidden, float(weights["scale"]))
    network.load_state_dict(weights)
    network.eval()
    for parameter in network.parameters():
        parameter.requires_grad_(False)
    return TrainedMapping(network=network, config=config, description=description)


@dataclass(frozen=True)
class RefineConfig:
    """PALAVRA's per-concept refinement.

    Attributes:
        steps: Adam steps per episode (0: keep the set network's tokens).
        lr: learning rate as a fraction of the vocabulary embeddings' mean norm.
        temperature: softmax temperature of the concept-vs-coarse contrast.
        anchor_weight: weight of the squared distance to the set network's token (relative to
            the squared token scale), which keeps the token where the map put it.
    """

    steps: int = 60
    lr: float = 0.02
    temperature: float = 0.05
    anchor_weight: float = 0.5


def refine_token(
    embedder: Embedder,
    start: torch.Tensor,
    support: torch.Tensor,
    coarse: str,
    templates: Sequence[str],
    config: RefineConfig,
) -> torch.Tensor:
    """PALAVRA's refinement of one concept's token on its own k support embeddings.

    Every prompt with the token must describe each support image better than the same prompt
    with the concept's coarse class in its place (a two-way softmax per image and template);
    no other concept is seen. Deterministic (full-batch Adam, no randomness).
    """
    if config.steps == 0:
        return start.detach().clone()
    scale = float(start.norm())
    token = start.detach().clone().requires_grad_(True)
    optimizer = torch.optim.Adam([token], lr=config.lr * max(scale, 1e-6))
    with torch.no_grad():
        rivals = embedder.encode_texts([t.replace("*", coarse) for t in templates])
    support = support.float()
    for _ in range(config.steps):
        mine = torch.cat([prompt_embeddings(embedder, t, token[None]) for t in templates])
        own = support @ mine.T  # (k, templates)
        other = support @ rivals.T
        logits = torch.stack([own, other], dim=-1) / config.temperature
        loss = F.cross_entropy(
            logits.reshape(-1, 2), torch.zeros(logits[..., 0].numel(), dtype=torch.long)
        )
        loss = loss + config.anchor_weight * (token - start).pow(2).sum() / max(scale**2, 1e-12)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    return token.detach()
