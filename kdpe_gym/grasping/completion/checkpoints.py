"""Completion checkpoints: a folder with the preset, the weights and the training state.

Layout::

    completion.json        format_version, method, preset (CompletionPreset.to_json()), step,
                           calibration (the voxel baselines' occupancy threshold)
    model.safetensors      the network's state dict
    training_state.pt      optimizer state and step, for ``--resume``

:func:`new_model` builds the network of a preset from its seed alone; :func:`load_model` reads
a checkpoint back (the ``artifact`` of the benchmark's completion methods).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.grasping.completion.models.hyper import HyperCompletion
from kdpe_gym.grasping.completion.models.initialisation import build_seeded
from kdpe_gym.grasping.completion.models.usn import USNCompletion
from kdpe_gym.grasping.completion.models.varley import VarleyCompletion
from kdpe_gym.grasping.completion.presets import CompletionPreset

FORMAT_VERSION = 1
CONFIG_FILE = "completion.json"
WEIGHTS_FILE = "model.safetensors"
STATE_FILE = "training_state.pt"

MODEL_CLASSES: dict[str, type[nn.Module]] = {
    "hyper": HyperCompletion,
    "varley": VarleyCompletion,
    "usn": USNCompletion,
}


def new_model(preset: CompletionPreset) -> nn.Module:
    """The untrained network of ``preset``, its weights drawn from ``preset.seed``."""
    model_class = MODEL_CLASSES[preset.method]
    return build_seeded(lambda: model_class(preset.model), preset.seed)


def save_checkpoint(
    out: Path,
    model: nn.Module,
    preset: CompletionPreset,
    step: int,
    state: dict[str, Any] | None,
    calibration: dict[str, float] | None = None,
    training: dict[str, Any] | None = None,
) -> None:
    """Write the checkpoint files atomically (each to a temporary file, then renamed); the
    config is written last, so a folder with a config always has matching weights.
    ``calibration`` (e.g. the voxel baselines' ``voxel_threshold``) goes into the config, and
    so does ``training`` (what the run had spent when it was written, e.g. ``cpu_seconds``)."""
    out.mkdir(parents=True, exist_ok=True)
    weights_tmp = out / (WEIGHTS_FILE + ".tmp")
    save_file({k: v.detach().contiguous() for k, v in model.state_dict().items()}, str(weights_tmp))
    os.replace(weights_tmp, out / WEIGHTS_FILE)
    if state is not None:
        state_tmp = out / (STATE_FILE + ".tmp")
        torch.save(state, state_tmp)
        os.replace(state_tmp, out / STATE_FILE)
    config = {
        "format_version": FORMAT_VERSION,
        "method": preset.method,
        "preset": preset.to_json(),
        "step": step,
        "calibration": dict(calibration or {}),
    }
    if training:
        config["training"] = dict(training)
    config_tmp = out / (CONFIG_FILE + ".tmp")
    config_tmp.write_text(json.dumps(config, indent=2))
    os.replace(config_tmp, out / CONFIG_FILE)


def read_config(path: str | Path) -> dict[str, Any]:
    """The ``completion.json`` of the checkpoint at ``path``."""
    path = Path(path)
    config_path = path / CONFIG_FILE
    if not config_path.is_file():
        raise MissingInputError(
            f"no completion checkpoint at {path} (no {CONFIG_FILE}); train one with "
            "`kdpe-gym train-completion --method METHOD --data DIR --out DIR`"
        )
    config = json.loads(config_path.read_text())
    if config.get("format_version") != FORMAT_VERSION:
        raise InputError(
            f"{path} has checkpoint format {config.get('format_version')}, "
            f"expected {FORMAT_VERSION}"
        )
    return config


def load_model(path: str | Path, device: str = "cpu") -> tuple[nn.Module, CompletionPreset, int]:
    """The trained network at ``path`` (eval mode), its preset and its training step."""
    path = Path(path)
    config = read_config(path)
    preset = CompletionPreset.from_json(config["preset"])
    model = new_model(preset)
    model.load_state_dict(load_file(str(path / WEIGHTS_FILE)))
    return model.to(device).eval(), preset, int(config["step"])
