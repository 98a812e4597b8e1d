"""Contrastive training of the compact dual encoder on image–caption pairs (CLIP's objective).

One step draws ``batch_size`` pairs, embeds the images (with a small random translation) and
the captions, and minimises the symmetric cross-entropy of the scaled cosine-similarity matrix.
The synthetic training split renders several views of each (concept, context) and so repeats
captions; pairs with the *same caption* in a batch are all treated as positives (the target row
is uniform over them) instead of as false negatives.

Reproducibility: the model is initialised from ``preset.seed`` inside a ``torch.random.fork_rng``
scope (the caller's global stream is untouched); step ``s`` draws its batch and augmentation
from a generator seeded by ``(preset.seed, s)`` alone, so a run resumed from a checkpoint at
step ``s`` continues exactly as the uninterrupted run (tested bit for bit).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F
from tqdm.auto import tqdm

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders import checkpoints
from kdpe_gym.retrieval.embedders.model import CompactDualEncoder, parameter_count
from kdpe_gym.retrieval.embedders.preprocessing import images_to_tensor
from kdpe_gym.retrieval.embedders.presets import EmbedderPreset
from kdpe_gym.retrieval.embedders.tokenizer import PromptTokenizer

MAX_LOGIT_SCALE = float(np.log(100.0))


@dataclass(frozen=True)
class CaptionedImages:
    """Training pairs held in memory.

    Attributes:
        images: H×W×3 uint8 images.
        captions: one caption per image.
        source: where the pairs came from (recorded in the checkpoint).
    """

    images: Sequence[np.ndarray]
    captions: Sequence[str]
    source: str = "in-memory"

    def __post_init__(self) -> None:
        if len(self.images) != len(self.captions):
            raise InputError(
                f"{len(self.images)} images but {len(self.captions)} captions in the training pairs"
            )
        if len(self.images) < 2:
            raise InputError("contrastive training needs at least 2 image-caption pairs")

    def fingerprint(self) -> str:
        """SHA-256 over the captions and image bytes (a resumed run must see the same data)."""
        digest = hashlib.sha256()
        for image, caption in zip(self.images, self.captions, strict=True):
            digest.update(caption.encode())
            digest.update(np.ascontiguousarray(image).tobytes())
        return digest.hexdigest()


def step_generator(seed: int, step: int) -> torch.Generator:
    """The generator of step ``step``'s batch and augmentation (a function of both only)."""
    state = np.random.SeedSequence([seed, step]).generate_state(2, dtype=np.uint32)
    return torch.Generator().manual_seed(int(state[0]) << 32 | int(state[1]))


def translate(images: torch.Tensor, jitter: int, generator: torch.Generator) -> torch.Tensor:
    """Each image shifted by up to ``jitter`` pixels each way (reflect-padded crop)."""
    if jitter == 0:
        return images
    size = images.shape[-1]
    padded = F.pad(images, (jitter,) * 4, mode="reflect")
    offsets = torch.randint(0, 2 * jitter + 1, (images.shape[0], 2), generator=generator)
    return torch.stack(
        [
            padded[i, :, dy : dy + size, dx : dx + size]
            for i, (dy, dx) in enumerate(offsets.tolist())
        ]
    )


def contrastive_loss(
    image_embeddings: torch.Tensor,
    text_embeddings: torch.Tensor,
    caption_ids: torch.Tensor,
    logit_scale: torch.Tensor,
) -> torch.Tensor:
    """Symmetric InfoNCE where every pair with the same caption id is a positive."""
    logits = logit_scale.exp() * image_embeddings @ text_embeddings.T
    positives = (caption_ids[:, None] == caption_ids[None, :]).float()
    targets = positives / positives.sum(dim=1, keepdim=True)
    return 0.5 * (F.cross_entropy(logits, targets) + F.cross_entropy(logits.T, targets))


def _optimizer(model: CompactDualEncoder, preset: EmbedderPreset) -> torch.optim.AdamW:
    no_decay_names = ("token_embedding", "positional_embedding", "logit_scale")
    decay, no_decay = [], []
    for name, parameter in model.named_parameters():
        if parameter.ndim < 2 or any(part in name for part in no_decay_names):
            no_decay.append(parameter)
        else:
            decay.append(parameter)
    return torch.optim.AdamW(
        [
            {"params": decay, "weight_decay": preset.weight_decay},
            {"params": no_decay, "weight_decay": 0.0},
        ],
        lr=preset.lr,
        betas=(0.9, 0.98),
        eps=1e-6,
    )


def _schedule(optimizer: torch.optim.Optimizer, preset: EmbedderPreset):
    def factor(step: int) -> float:
        if step < preset.warmup_steps:
            return (step + 1) / preset.warmup_steps
        progress = (step - preset.warmup_steps) / max(1, preset.steps - preset.warmup_steps)
        return 0.5 * (1.0 + float(np.cos(np.pi * min(1.0, progress))))

    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


def _vocabulary_ids(tokenizer: PromptTokenizer, token_ids: torch.Tensor) -> list[int]:
    ids = torch.unique(token_ids).tolist()
    special = {0, tokenizer.start_id, tokenizer.end_id}
    return [i for i in ids if i not in special]


def train_embedder(
    pairs: CaptionedImages,
    preset: EmbedderPreset,
    out: Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Train a compact dual encoder on ``pairs`` and write its checkpoint folder ``out``.

    Args:
        pairs: the image–caption pairs (the synthetic *training* split).
        preset: architecture and optimisation settings.
        out: checkpoint folder (format in :mod:`~kdpe_gym.retrieval.embedders.checkpoints`).
        resume: continue an unfinished checkpoint in ``out`` (same preset and data required);
            a finished one is returned as is.
        overwrite: start over even if ``out`` holds a checkpoint.
        progress: show a tqdm bar.

    Returns:
        ``out``.
    """
    out = Path(out)
    exists = (out / checkpoints.DESCRIPTION_FILE).exists()
    if exists and not (resume or overwrite):
        raise InputError(
            f"{out} already holds an embedder checkpoint; pass --resume to continue it or "
            "--overwrite to start over"
        )
    tokenizer = PromptTokenizer(preset.model.context_length)
    caption_index = {caption: i for i, caption in enumerate(dict.fromkeys(pairs.captions))}
    caption_ids = torch.tensor([caption_index[c] for c in pairs.captions])
    token_ids = tokenizer.tokenize(list(caption_index))
    images = (images_to_tensor(pairs.images, preset.model.image_size) * 255).round().to(torch.uint8)
    fingerprint = pairs.fingerprint()

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(preset.seed)
        model = CompactDualEncoder(preset.model)
    optimizer = _optimizer(model, preset)
    scheduler = _schedule(optimizer, preset)
    start, wall_before, last_loss = 0, 0.0, float("nan")
    if exists and resume and not overwrite:
        description = checkpoints.read_description(out)
        training = description["training"]
        if training.get("preset") != preset.to_json():
            raise InputError(
                f"{out} was trained with preset {training.get('preset', {}).get('name')!r} and "
                "other settings; resume with the same preset and options, or --overwrite"
            )
        if training.get("data_sha256") != fingerprint:
            raise InputError(f"{out} was trained on other data; resume with the same --data")
        if description["complete"]:
            return out
        model, _ = checkpoints.load_model(out)
        state = torch.load(out / checkpoints.STATE_FILE, weights_only=True)
        optimizer = _optimizer(model, preset)
        scheduler = _schedule(optimizer, preset)
        # After the scheduler: building it rewrites the groups' lr, loading restores them.
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start = int(state["step"])
        wall_before = float(training.get("wall_s", 0.0))
        last_loss = float(training.get("loss", float("nan")))

    vocabulary = _vocabulary_ids(tokenizer, token_ids)

    def save(step: int, wall: float) -> None:
        complete = step >= preset.steps
        checkpoints.save_checkpoint(
            out,
            model,
            vocabulary,
            training={
                "preset": preset.to_json(),
                "steps_done": step,
                "pairs": len(pairs.captions),
                "distinct_captions": len(caption_index),
                "data": pairs.source,
                "data_sha256": fingerprint,
                "loss": last_loss,
                "wall_s": round(wall, 2),
                "parameters": parameter_count(model),
                "torch": torch.__version__,
            },
            complete=complete,
            training_state={
                "optimizer": optimizer.state_dict(),
                "scheduler": scheduler.state_dict(),
                "step": step,
            },
        )
        if complete:
            (out / checkpoints.STATE_FILE).unlink(missing_ok=True)

    started = time.perf_counter()
    model.train()
    bar = tqdm(
        range(start, preset.steps),
        initial=start,
        total=preset.steps,
        desc="train-embedder",
        disable=not progress,
    )
    for step in bar:
        generator = step_generator(preset.seed, step)
        count = len(caption_ids)
        batch = torch.randperm(count, generator=generator)[: min(preset.batch_size, count)]
        batch_images = translate(images[batch].float() / 255.0, preset.jitter, generator)
        batch_captions = caption_ids[batch]
        image_embeddings = model.encode_images(batch_images)
        text_embeddings = model.encode_token_ids(token_ids[batch_captions])
        loss = contrastive_loss(
            image_embeddings, text_embeddings, batch_captions, model.logit_scale
        )
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        with torch.no_grad():
            model.logit_scale.clamp_(0.0, MAX_LOGIT_SCALE)
        last_loss = float(loss.detach())
        bar.set_postfix(loss=f"{last_loss:.3f}")
        done = step + 1
        if done % preset.save_every == 0 or done == preset.steps:
            save(done, wall_before + time.perf_counter() - started)
    bar.close()
    if start >= preset.steps:
        save(preset.steps, wall_before)
    return out
