"""Contrastive training of the compact dual encoder on image–caption pairs (CLIP's objective).

One step draws ``batch_size`` pairs, embeds the images (augmented by :func:`augment`) and the
captions, and minimises the symmetric cross-entropy of the scaled cosine-similarity matrix.
Pairs of the same *group* (the synthetic set's scene: the same concepts in the same context,
whatever the camera and the caption's wording) or with the same caption text are all treated
as positives of each other (the target row is uniform over them) instead of as false
negatives. Augmentations keep the caption true: a crop that keeps most of the image, a
translation, brightness and contrast changes that do not change a hue (a described colour
stays that colour) and a horizontal flip only where the pair allows it (no left/right in the
caption, no mirror rendition).

A validation callback (``validate``) may score the model every ``validate_every`` steps on
another dataset; the scores form the learning curve stored in the checkpoint, and the best
model so far is kept in ``OUT/best`` (:data:`BEST_DIR`).

Reproducibility: the model is initialised from ``preset.seed`` inside a ``torch.random.fork_rng``
scope (the caller's global stream is untouched); step ``s`` draws its batch and augmentation
from a generator seeded by ``(preset.seed, s)`` alone, so a run resumed from a checkpoint at
step ``s`` continues exactly as the uninterrupted run (tested bit for bit).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Sequence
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
BEST_DIR = "best"
"""Sub-folder of the checkpoint that holds the model with the best validation score."""


@dataclass(frozen=True)
class CaptionedImages:
    """Training pairs held in memory.

    Attributes:
        images: H×W×3 uint8 images.
        captions: one caption per image.
        source: where the pairs came from (recorded in the checkpoint).
        groups: per pair, a group id: pairs of one group are positives of each other (the
            synthetic set's scene); ``None``: only pairs with the same caption are.
        flippable: per pair, whether a horizontal flip keeps its caption true; ``None``:
            never flip.
    """

    images: Sequence[np.ndarray]
    captions: Sequence[str]
    source: str = "in-memory"
    groups: Sequence[int] | None = None
    flippable: Sequence[bool] | None = None

    def __post_init__(self) -> None:
        if len(self.images) != len(self.captions):
            raise InputError(
                f"{len(self.images)} images but {len(self.captions)} captions in the training pairs"
            )
        if len(self.images) < 2:
            raise InputError("contrastive training needs at least 2 image-caption pairs")
        for name in ("groups", "flippable"):
            values = getattr(self, name)
            if values is not None and len(values) != len(self.images):
                raise InputError(f"{len(values)} {name} for {len(self.images)} training pairs")

    def fingerprint(self) -> str:
        """SHA-256 over the captions, image bytes, groups and flip flags (a resumed run must
        see the same data)."""
        digest = hashlib.sha256()
        for image, caption in zip(self.images, self.captions, strict=True):
            digest.update(caption.encode())
            digest.update(np.ascontiguousarray(image).tobytes())
        if self.groups is not None:
            digest.update(np.asarray(self.groups, dtype=np.int64).tobytes())
        if self.flippable is not None:
            digest.update(np.asarray(self.flippable, dtype=np.bool_).tobytes())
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


def augment(
    images: torch.Tensor,
    preset: EmbedderPreset,
    flippable: torch.Tensor,
    generator: torch.Generator,
) -> torch.Tensor:
    """The caption-preserving augmentations of ``preset`` applied to a ``(B, 3, S, S)`` batch
    in [0, 1]: a crop of a random share in ``[crop_scale, 1]`` of the side, resized back; the
    translation of :func:`translate`; brightness and contrast factors in ``1 ± brightness`` and
    ``1 ± contrast`` applied to intensities (each pixel's channel ratios kept); a horizontal
    flip, with probability 1/2, where ``flippable``. Every draw comes from ``generator``, in a
    fixed order."""
    count, _, size, _ = images.shape
    if preset.crop_scale < 1.0:
        shares = preset.crop_scale + (1.0 - preset.crop_scale) * torch.rand(
            count, generator=generator
        )
        corners = torch.rand((count, 2), generator=generator)
        crops = []
        for i in range(count):
            side = max(8, round(float(shares[i]) * size))
            y, x = (int(v) for v in (corners[i] * (size - side)).round().tolist())
            patch = images[i : i + 1, :, y : y + side, x : x + side]
            crops.append(F.interpolate(patch, size=(size, size), mode="bilinear"))
        images = torch.cat(crops)
    images = translate(images, preset.jitter, generator)
    if preset.brightness > 0 or preset.contrast > 0:
        factors = 1.0 + (2.0 * torch.rand((count, 2), generator=generator) - 1.0) * torch.tensor(
            [preset.brightness, preset.contrast]
        )
        # Contrast acts on each pixel's intensity and rescales its colour vector with it, so
        # the channels' ratios (the hue a caption names) stay as they were.
        intensity = images.mean(dim=1, keepdim=True)
        mean = intensity.mean(dim=(2, 3), keepdim=True)
        target = ((intensity - mean) * factors[:, 1, None, None, None] + mean).clamp_min(0.0)
        images = images * (target / intensity.clamp_min(1e-6))
        images = (images * factors[:, 0, None, None, None]).clamp(0.0, 1.0)
    if preset.flip:
        flips = (torch.rand(count, generator=generator) < 0.5) & flippable
        images = torch.where(flips[:, None, None, None], images.flip(-1), images)
    return images


def contrastive_loss(
    image_embeddings: torch.Tensor,
    text_embeddings: torch.Tensor,
    caption_ids: torch.Tensor,
    logit_scale: torch.Tensor,
    group_ids: torch.Tensor | None = None,
) -> torch.Tensor:
    """Symmetric InfoNCE where every pair with the same caption id, or the same group id when
    groups are given, is a positive."""
    logits = logit_scale.exp() * image_embeddings @ text_embeddings.T
    positives = caption_ids[:, None] == caption_ids[None, :]
    if group_ids is not None:
        positives = positives | (group_ids[:, None] == group_ids[None, :])
    positives = positives.float()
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
    validate: Callable[[CompactDualEncoder], dict[str, float]] | None = None,
    validate_every: int = 0,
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
        validate: scores the model (in eval mode, no gradients) on a validation set; its
            ``"score"`` entry chooses the model kept in ``out/best``. ``None``: no validation.
        validate_every: steps between validations (and at the last step); 0 turns them off.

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
    group_ids = None if pairs.groups is None else torch.tensor(list(pairs.groups))
    flippable = torch.zeros(len(caption_ids), dtype=torch.bool)
    if pairs.flippable is not None:
        flippable = torch.tensor([bool(v) for v in pairs.flippable])
    token_ids = tokenizer.tokenize(list(caption_index))
    images = (images_to_tensor(pairs.images, preset.model.image_size) * 255).round().to(torch.uint8)
    fingerprint = pairs.fingerprint()

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(preset.seed)
        model = CompactDualEncoder(preset.model)
    optimizer = _optimizer(model, preset)
    scheduler = _schedule(optimizer, preset)
    start, wall_before, last_loss = 0, 0.0, float("nan")
    curve: list[dict[str, float]] = []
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
        curve = [dict(point) for point in training.get("validation", [])]

    vocabulary = _vocabulary_ids(tokenizer, token_ids)

    def description(step: int, wall: float) -> dict:
        best = max(curve, key=lambda point: point["score"]) if curve else None
        return {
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
            "validation": curve,
            "best_step": None if best is None else int(best["step"]),
        }

    def save(step: int, wall: float) -> None:
        complete = step >= preset.steps
        checkpoints.save_checkpoint(
            out,
            model,
            vocabulary,
            training=description(step, wall),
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
        batch_images = augment(images[batch].float() / 255.0, preset, flippable[batch], generator)
        batch_captions = caption_ids[batch]
        image_embeddings = model.encode_images(batch_images)
        text_embeddings = model.encode_token_ids(token_ids[batch_captions])
        loss = contrastive_loss(
            image_embeddings,
            text_embeddings,
            batch_captions,
            model.logit_scale,
            None if group_ids is None else group_ids[batch],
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
        wall = wall_before + time.perf_counter() - started
        due = validate_every > 0 and (done % validate_every == 0 or done == preset.steps)
        if validate is not None and due:
            model.eval()
            with torch.no_grad():
                scores = {key: float(value) for key, value in validate(model).items()}
            model.train()
            if "score" not in scores:
                raise InputError("the validation callback must return a 'score' entry")
            improved = not curve or scores["score"] > max(p["score"] for p in curve)
            curve.append({"step": done, "wall_s": round(wall, 2), **scores})
            if improved:
                checkpoints.save_checkpoint(
                    out / BEST_DIR, model, vocabulary, training=description(done, wall),
                    complete=True,
                )  # fmt: skip
            bar.write(
                f"validation at step {done}: "
                + ", ".join(f"{key} {value:.4f}" for key, value in scores.items())
            )
            wall = wall_before + time.perf_counter() - started
        if done % preset.save_every == 0 or done == preset.steps or due:
            save(done, wall)
    bar.close()
    if start >= preset.steps:
        save(preset.steps, wall_before)
    return out
