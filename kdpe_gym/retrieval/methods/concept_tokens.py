"""Learned concept tokens: textual inversion for retrieval from the k support images.

For every concept of an episode one vector ``v_c`` in the text tower's token-embedding space is
optimised so that prompts containing it ("a photo of *", …, with ``v_c`` at the ``*``) embed
close to the concept's support images and away from the other concepts' (PALAVRA's
fine-tuning step, Cohen et al. 2022, as textual inversion for retrieval):

- ``contrastive``: symmetric cross-entropy between the prompt embeddings and all support images
  of the episode at temperature ``temperature`` (text → its concept's k images, uniform target;
  image → its concept's mean prompt embedding);
- ``alignment``: ``alignment_weight ×`` (``1 − cos``) between each prompt embedding and the
  concept's mean support embedding (keeps a signal when an episode has a single concept);
- ``manifold``: ``manifold_weight ×`` the squared distance from ``v_c`` to its nearest learned
  vocabulary embedding, relative to their mean squared norm. This is SEARLE's idea (Baldrati et
  al. 2023) that a pseudo-word should stay where real words live, which the thesis credits
  for its compositionality; here in its simplest, GPT-free form.

``v_c`` starts at the mean embedding of the tokens of the concept's coarse description (PALAVRA
starts from the class word), or at the vocabulary mean when there is none. The optimisation is
full-batch Adam with no randomness, so it is deterministic for a given embedder and support set.
At query time each ``*`` of the query is replaced by its concept's token (the query's own
context words stay), so one token serves every context and multi-concept query.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch.nn import functional as F

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders.protocol import Embedder

DEFAULT_TEMPLATES: tuple[str, ...] = ("*", "a photo of *", "a picture of *", "a rendering of *")


@dataclass(frozen=True)
class TokenConfig:
    """Settings of :func:`learn_concept_tokens`.

    Attributes:
        templates: prompts with one ``*`` the token is trained in.
        steps: Adam steps.
        lr: learning rate as a fraction of the vocabulary embeddings' mean norm.
        temperature: softmax temperature of the contrastive term.
        alignment_weight: weight of the prompt-to-prototype cosine term.
        manifold_weight: weight of the nearest-vocabulary regulariser.
        init: ``"coarse"`` (mean token of the coarse description) or ``"vocabulary"``.
    """

    templates: tuple[str, ...] = DEFAULT_TEMPLATES
    steps: int = 150
    lr: float = 0.05
    temperature: float = 0.05
    alignment_weight: float = 0.25
    manifold_weight: float = 0.1
    init: str = "coarse"

    def __post_init__(self) -> None:
        if not self.templates or any(t.count("*") != 1 for t in self.templates):
            raise InputError("every token template needs exactly one '*'")
        if (
            self.steps < 0
            or self.lr <= 0
            or self.temperature <= 0
            or self.manifold_weight < 0
            or self.alignment_weight < 0
        ):
            raise InputError(f"bad token settings: {self}")
        if self.init not in ("coarse", "vocabulary"):
            raise InputError(f"token init must be 'coarse' or 'vocabulary', got {self.init!r}")


@dataclass(frozen=True)
class LearnedTokens:
    """One learned token per concept and the optimisation's trace.

    Attributes:
        vectors: ``(num_concepts, token_width)`` on CPU, row ``c`` for concept ``c``.
        losses: total loss at each step (``steps + 1`` values: before and after every step).
    """

    vectors: torch.Tensor
    losses: tuple[float, ...]


def _initial_vectors(
    embedder: Embedder,
    vocabulary: torch.Tensor,
    init_texts: Sequence[str] | None,
    count: int,
    config: TokenConfig,
) -> torch.Tensor:
    table = embedder.token_embedding_table().detach().float().cpu()
    fallback = vocabulary.mean(dim=0)
    if config.init == "vocabulary" or init_texts is None:
        return fallback.expand(count, -1).clone()
    tokenizer = embedder.tokenizer
    known = set(embedder.vocabulary_ids().tolist())
    special = {0, tokenizer.start_id, tokenizer.end_id, tokenizer.placeholder_id}
    rows = []
    for ids in tokenizer.tokenize(list(init_texts)).tolist():
        words = [i for i in ids if i not in special and i in known]
        rows.append(table[words].mean(dim=0) if words else fallback)
    return torch.stack(rows)


def learn_concept_tokens(
    embedder: Embedder,
    support_embeddings: torch.Tensor,
    init_texts: Sequence[str] | None = None,
    config: TokenConfig | None = None,
) -> LearnedTokens:
    """Learn one token per concept from its support-image embeddings.

    Args:
        embedder: the frozen embedder (its text tower is run with the tokens inserted).
        support_embeddings: ``(num_concepts, k, d)`` L2-normalised image embeddings.
        init_texts: per concept, the text whose mean token embedding starts its token (the
            coarse description); ``None`` starts every token at the vocabulary mean.
        config: the optimisation settings (default :class:`TokenConfig`).

    Returns:
        The tokens, row ``c`` for concept ``c``.
    """
    if support_embeddings.ndim != 3 or support_embeddings.shape[1] < 1:
        shape = tuple(support_embeddings.shape)
        raise InputError(f"support embeddings must be (concepts, k >= 1, d), got {shape}")
    config = config or TokenConfig()
    count, shots, _ = support_embeddings.shape
    if init_texts is not None and len(init_texts) != count:
        raise InputError(f"{len(init_texts)} init texts for {count} concepts")
    device = embedder.device
    table = embedder.token_embedding_table().detach().float()
    vocabulary = table[embedder.vocabulary_ids().to(table.device)].cpu()
    scale = float(vocabulary.norm(dim=1).mean())
    mean_square = float(vocabulary.pow(2).sum(dim=1).mean())
    vocabulary = vocabulary.to(device)

    tokenizer = embedder.tokenizer
    template_ids = tokenizer.tokenize(list(config.templates))
    if not torch.all(tokenizer.placeholder_count(template_ids) == 1):
        raise InputError("a token template lost its '*' to truncation; shorten it")
    template_ids = template_ids.to(device)
    base = table.to(device)[template_ids]
    slot = (template_ids == tokenizer.placeholder_id)[None, :, :, None]
    num_templates, length = template_ids.shape
    flat_ids = template_ids.repeat(count, 1)

    support = support_embeddings.to(device).float()
    flat_support = support.reshape(count * shots, -1)
    prototypes = F.normalize(support.mean(dim=1), dim=-1)
    owner = torch.arange(count, device=device)
    text_targets = (owner[:, None] == owner.repeat_interleave(shots)[None, :]).float() / shots
    text_targets = text_targets.repeat_interleave(num_templates, dim=0)

    vectors = _initial_vectors(embedder, vocabulary.cpu(), init_texts, count, config).to(device)
    vectors.requires_grad_(True)
    optimizer = torch.optim.Adam([vectors], lr=config.lr * scale)

    def loss_value() -> torch.Tensor:
        edited = torch.where(slot, vectors[:, None, None, :], base[None])
        texts = embedder.encode_token_embeddings(
            flat_ids, edited.reshape(count * num_templates, length, -1)
        )
        text_logits = texts @ flat_support.T / config.temperature
        contrastive_text = F.cross_entropy(text_logits, text_targets)
        concept_texts = F.normalize(texts.reshape(count, num_templates, -1).mean(dim=1), dim=-1)
        image_logits = flat_support @ concept_texts.T / config.temperature
        contrastive_image = F.cross_entropy(image_logits, owner.repeat_interleave(shots))
        alignment = (
            1.0 - (texts.reshape(count, num_templates, -1) * prototypes[:, None, :]).sum(-1).mean()
        )
        with torch.no_grad():
            nearest = torch.cdist(vectors, vocabulary).argmin(dim=1)
        manifold = (vectors - vocabulary[nearest]).pow(2).sum(dim=1).mean() / mean_square
        return (
            0.5 * (contrastive_text + contrastive_image)
            + config.alignment_weight * alignment
            + config.manifold_weight * manifold
        )

    losses = []
    for _ in range(config.steps):
        loss = loss_value()
        losses.append(float(loss.detach()))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        losses.append(float(loss_value()))
    return LearnedTokens(vectors=vectors.detach().cpu(), losses=tuple(losses))


def encode_with_tokens(
    embedder: Embedder, text: str, concept_ids: Sequence[int], tokens: torch.Tensor
) -> torch.Tensor:
    """``(d,)`` embedding of ``text`` with its i-th ``*`` replaced by ``tokens[concept_ids[i]]``."""
    tokenizer = embedder.tokenizer
    token_ids = tokenizer.tokenize([text])
    positions = (token_ids[0] == tokenizer.placeholder_id).nonzero().flatten()
    if len(positions) != len(concept_ids):
        raise InputError(
            f"query {text!r}: {len(positions)} '*' tokens fit the context of "
            f"{tokenizer.context_length} tokens, but it names {len(concept_ids)} concepts"
        )
    table = embedder.token_embedding_table()
    edited = table[token_ids.to(table.device)].clone()
    for position, concept in zip(positions.tolist(), concept_ids, strict=True):
        edited[0, position] = tokens[concept].to(edited)
    with torch.no_grad():
        return embedder.encode_token_embeddings(token_ids, edited)[0].float().cpu()
