"""The compact embedder's checkpoint: a folder with a JSON description and safetensors weights.

Format (``format: "kdpe-gym-compact-embedder"``, ``version: 1``)::

    CHECKPOINT/
      embedder.json        format, version, complete (bool), model (DualEncoderConfig fields),
                           tokenizer ({"name": "open_clip-bpe", "context_length": L}),
                           vocabulary_ids (token ids seen in the training captions),
                           training (preset, steps_done, pairs, data, seed, loss, wall_s, ...)
      model.safetensors    the CompactDualEncoder state dict (float32)
      training_state.pt    only while resumable: optimizer and LR-scheduler state, step

``load_compact_embedder(path)`` needs only the first two. Every file is written to a temporary
name and moved into place (``os.replace``), ``embedder.json`` last, so an interrupted write
leaves the previous checkpoint whole.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.embedders.compact import CompactEmbedder
from kdpe_gym.retrieval.embedders.model import CompactDualEncoder, DualEncoderConfig

FORMAT = "kdpe-gym-compact-embedder"
VERSION = 1
DESCRIPTION_FILE = "embedder.json"
WEIGHTS_FILE = "model.safetensors"
STATE_FILE = "training_state.pt"
TOKENIZER_NAME = "open_clip-bpe"


def _atomic_write_bytes(path: Path, write: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def save_checkpoint(
    out: Path,
    model: CompactDualEncoder,
    vocabulary_ids: list[int],
    training: dict[str, Any],
    complete: bool,
    training_state: dict[str, Any] | None = None,
) -> None:
    """Write (or overwrite) the checkpoint folder ``out``; ``embedder.json`` goes last."""
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous() for k, v in model.state_dict().items()}
    _atomic_write_bytes(out / WEIGHTS_FILE, lambda tmp: save_file(state, str(tmp)))
    if training_state is not None:
        _atomic_write_bytes(out / STATE_FILE, lambda tmp: torch.save(training_state, tmp))
    description = {
        "format": FORMAT,
        "version": VERSION,
        "complete": complete,
        "model": model.config.to_json(),
        "tokenizer": {"name": TOKENIZER_NAME, "context_length": model.config.context_length},
        "vocabulary_ids": sorted(int(i) for i in vocabulary_ids),
        "training": training,
    }
    text = json.dumps(description, indent=1)
    _atomic_write_bytes(out / DESCRIPTION_FILE, lambda tmp: tmp.write_text(text))


def read_description(path: Path) -> dict[str, Any]:
    """The checked ``embedder.json`` of the checkpoint folder ``path``."""
    path = Path(path)
    if not path.exists():
        raise MissingInputError(f"embedder checkpoint {path} does not exist")
    file = path / DESCRIPTION_FILE if path.is_dir() else path
    if file.name != DESCRIPTION_FILE or not file.exists():
        raise InputError(
            f"{path} is not a kdpe-gym embedder checkpoint (no {DESCRIPTION_FILE}); train one "
            "with `kdpe-gym train-embedder` or pass open_clip:MODEL:WEIGHTS"
        )
    try:
        description = json.loads(file.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{file} is not valid JSON: {exc}") from None
    if description.get("format") != FORMAT:
        raise InputError(f"{file}: format is {description.get('format')!r}, expected {FORMAT!r}")
    if description.get("version") != VERSION:
        raise InputError(
            f"{file}: version {description.get('version')} is not supported (this package "
            f"reads version {VERSION})"
        )
    return description


def load_model(path: Path) -> tuple[CompactDualEncoder, dict[str, Any]]:
    """The :class:`CompactDualEncoder` of checkpoint ``path`` and its description."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    description = read_description(path)
    try:
        config = DualEncoderConfig.from_json(description["model"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{folder / DESCRIPTION_FILE}: bad model config: {exc}") from None
    weights = folder / WEIGHTS_FILE
    if not weights.exists():
        raise MissingInputError(f"embedder checkpoint {folder} has no {WEIGHTS_FILE}")
    # The weights replace every parameter; a fork keeps module initialisation off the caller's
    # global torch stream.
    with torch.random.fork_rng(devices=[]):
        model = CompactDualEncoder(config)
    try:
        model.load_state_dict(load_file(str(weights)))
    except RuntimeError as exc:
        raise InputError(f"{weights} does not fit its embedder.json: {exc}") from None
    return model, description


def load_compact_embedder(
    path: str | Path, device: str | torch.device = "cpu", batch_size: int = 64
) -> CompactEmbedder:
    """The frozen :class:`CompactEmbedder` stored in checkpoint folder ``path``."""
    model, description = load_model(Path(path))
    if not description.get("complete", False):
        done = description.get("training", {}).get("steps_done")
        raise InputError(
            f"embedder checkpoint {path} is unfinished (step {done}); resume it with "
            "`kdpe-gym train-embedder ... --resume`"
        )
    vocabulary = torch.tensor(description.get("vocabulary_ids") or [], dtype=torch.long)
    return CompactEmbedder(
        model,
        vocabulary_ids=vocabulary if len(vocabulary) else None,
        device=device,
        batch_size=batch_size,
    )
