"""Train LeRobot's Diffusion Policy on a kdpe-gym dataset and write a LeRobot checkpoint.

Two denoisers (``backbone``): ``cnn`` is LeRobot's ``DiffusionPolicy`` (1-D UNet, checkpoint type
``diffusion_min_range``, :mod:`kdpe_gym.manipulation.policies.diffusion_min_range`);
``transformer`` is
kdpe-gym's ``DiffusionTransformerPolicy`` (checkpoint type ``diffusion_transformer``,
:mod:`kdpe_gym.manipulation.policies.diffusion_transformer`), the same policy with a time-series
transformer
in place of the UNet.

The loop uses LeRobot's own pieces — ``LeRobotDataset`` with ``delta_timestamps`` for action
chunks, ``DiffusionPolicy``, its pre/post processors, its optimizer and LR-scheduler presets —
and adds what the thesis setting needs on top of LeRobot's defaults:

- min-max statistics widened to a minimum range
(:mod:`kdpe_gym.manipulation.policies.normalization`), and
  the object state normalized too (LeRobot leaves ``ENV`` features unnormalized by default);
- padded action steps past an episode's end masked out of the loss;
- ``pretrained_backbone_weights=None`` (nothing is downloaded);
- a resumable checkpoint every ``save_freq`` steps;
- training windows cut from the table held in memory (:mod:`kdpe_gym.manipulation.training.chunks`,
same
  semantics as LeRobot's ``delta_timestamps``, ~100× faster to fetch); camera frames are
  decoded once by LeRobot's video reader and held as ``uint8``; only datasets whose decoded
  frames exceed :data:`~kdpe_gym.manipulation.training.chunks.MAX_IMAGE_BYTES` go through LeRobot's
  ``DataLoader`` (where ``num_workers`` applies).

The output folder *is* the checkpoint: ``config.json``, ``model.safetensors`` and the policy
pre/post processors, loadable with ``DiffusionMinRangePolicy.from_pretrained`` (or
``DiffusionTransformerPolicy.from_pretrained``) and ``lerobot-eval --policy.path``. Image
policies use the preset's camera encoder (``image_encoder``: LeRobot's ResNet-18 or the compact
CNN of :mod:`kdpe_gym.manipulation.policies.image_encoders`), saved in ``config.json``.
``training_state.pt`` beside them holds the optimizer, LR scheduler, step and
random states for ``resume``. The global torch RNG is used only inside a ``fork_rng`` scope
(LeRobot's loss draws its noise from it), so the caller's stream is left untouched.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import MISSING, asdict, fields
from pathlib import Path

import torch

from kdpe_gym.contracts.features import ACTION, IMAGE_FEATURE_PREFIX, OBS_ENV_STATE, OBS_STATE
from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.policies.normalization import widen_min_max
from kdpe_gym.manipulation.training.chunks import MAX_IMAGE_BYTES, InMemoryChunks, image_bytes
from kdpe_gym.manipulation.training.presets import TrainingPreset

STATE_FILE = "training_state.pt"
RUN_FILE = "kdpe_training.json"
BACKBONES = ("cnn", "transformer")
STATE_KEY = OBS_STATE
ENV_STATE_KEY = OBS_ENV_STATE
ACTION_KEY = ACTION
IMAGE_PREFIX = IMAGE_FEATURE_PREFIX


def dataset_meta(root: Path):
    """LeRobot's metadata of the finished kdpe-gym dataset at ``root``."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    from kdpe_gym.manipulation.datasets.lerobot_io import read_marker

    marker = read_marker(root)
    meta = LeRobotDatasetMetadata(marker["repo_id"], root=root)
    return meta


def _policy_class(backbone: str):
    """The LeRobot policy class that trains ``backbone``."""
    if backbone == "transformer":
        from kdpe_gym.manipulation.policies.diffusion_transformer import (
            modeling_diffusion_transformer as modeling,
        )

        return modeling.DiffusionTransformerPolicy
    from kdpe_gym.manipulation.policies.diffusion_min_range.modeling_diffusion_min_range import (
        DiffusionMinRangePolicy,
    )

    return DiffusionMinRangePolicy


DATA_PATHS = ("auto", "memory", "loader")
"""Where :func:`train` takes its windows from (see its ``data_path``)."""

OBSERVATIONS = ("auto", "low_dim", "image", "all")
"""Which dataset features a policy sees: ``low_dim`` = robot state + object state; ``image``
= robot state + cameras (robomimic's image policies: no privileged object state, so what a
camera sees matters); ``all`` = everything; ``auto`` = ``image`` if the dataset has cameras,
else ``low_dim``."""


def resolve_observations(features: dict, observations: str = "auto") -> str:
    """The concrete observation set (``low_dim``, ``image`` or ``all``) for these features."""
    if observations not in OBSERVATIONS:
        raise ValueError(f"unknown observations {observations!r}; choose one of {OBSERVATIONS}")
    has_images = any(k.startswith(IMAGE_PREFIX) for k in features)
    if observations == "auto":
        return "image" if has_images else "low_dim"
    if observations in ("image", "all") and not has_images:
        raise ValueError(
            f"observations={observations!r} needs camera features, but the dataset has none "
            f"({sorted(features)}); collect it with --images or train with low_dim"
        )
    return observations


def build_config(
    meta,
    preset: TrainingPreset,
    device: str,
    backbone: str = "cnn",
    *,
    observations: str = "auto",
):
    """The policy config for a dataset's features under ``preset``: a ``DiffusionConfig``
    (``cnn``) or a ``DiffusionTransformerConfig`` (``transformer``), seeing the features that
    ``observations`` names (see :data:`OBSERVATIONS`).

    Both engines write the same types: ``diffusion_min_range`` (LeRobot's UNet policy whose
    processors widen narrow min-max ranges) or ``diffusion_transformer``. This module's loop
    widens the statistics itself too; widening is idempotent, so that changes nothing.
    """
    from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature

    features = meta.features
    for key in (STATE_KEY, ACTION_KEY):
        if key not in features:
            raise ValueError(
                f"the dataset lacks {key!r} (it has {sorted(features)}); write it with "
                "kdpe_gym.manipulation.datasets.lerobot_io.write_dataset"
            )
    mode = resolve_observations(features, observations)
    inputs = {STATE_KEY: PolicyFeature(FeatureType.STATE, tuple(features[STATE_KEY]["shape"]))}
    if ENV_STATE_KEY in features and mode in ("low_dim", "all"):
        inputs[ENV_STATE_KEY] = PolicyFeature(
            FeatureType.ENV, tuple(features[ENV_STATE_KEY]["shape"])
        )
    image_shape = None
    cameras = sorted(k for k in features if k.startswith(IMAGE_PREFIX))
    for key in cameras if mode in ("image", "all") else []:
        h, w, c = features[key]["shape"]
        image_shape = (h, w)
        inputs[key] = PolicyFeature(FeatureType.VISUAL, (c, h, w))
    outputs = {ACTION_KEY: PolicyFeature(FeatureType.ACTION, tuple(features[ACTION_KEY]["shape"]))}
    crop = None if image_shape is None else _crop_shape(preset, image_shape)
    encoder = {
        "image_encoder": preset.image_encoder,
        "compact_channels": tuple(preset.compact_channels),
    }
    if backbone == "transformer":
        from kdpe_gym.manipulation.policies.diffusion_transformer import DiffusionTransformerConfig

        config_class = DiffusionTransformerConfig
        network = {
            "n_layer": preset.n_layer,
            "n_head": preset.n_head,
            "n_emb": preset.n_emb,
            "p_drop_emb": preset.p_drop_emb,
            "p_drop_attn": preset.p_drop_attn,
            "causal_attn": preset.causal_attn,
            "min_range": preset.min_range,
            **encoder,
        }
    elif backbone == "cnn":
        from kdpe_gym.manipulation.policies.diffusion_min_range import DiffusionMinRangeConfig

        config_class = DiffusionMinRangeConfig
        network = {
            "down_dims": tuple(preset.down_dims),
            "min_range": preset.min_range,
            **encoder,
        }
    else:
        raise ValueError(f"unknown backbone {backbone!r}; available: {list(BACKBONES)}")
    return config_class(
        **network,
        input_features=inputs,
        output_features=outputs,
        device=device,
        horizon=preset.horizon,
        n_obs_steps=preset.n_obs_steps,
        n_action_steps=preset.n_action_steps,
        drop_n_last_frames=preset.horizon - preset.n_action_steps - preset.n_obs_steps + 1,
        normalization_mapping={
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        },
        pretrained_backbone_weights=None,
        use_group_norm=True,
        crop_shape=crop,
        noise_scheduler_type=preset.eval_scheduler,
        num_inference_steps=preset.eval_inference_steps,
        num_train_timesteps=preset.num_train_timesteps,
        do_mask_loss_for_padding=preset.mask_padding,
        optimizer_lr=preset.lr,
        optimizer_betas=tuple(preset.betas),
        optimizer_weight_decay=preset.weight_decay,
        scheduler_warmup_steps=preset.warmup_steps,
        push_to_hub=False,
    )


def _crop_shape(preset: TrainingPreset, image_shape: tuple[int, int]) -> tuple[int, int]:
    """The (H, W) training crop of ``preset`` for cameras of ``image_shape``: its
    ``crop_size`` square, else 90 % of each side; refuses cameras of another size than the
    preset's ``image_size``."""
    if preset.image_size is not None and tuple(image_shape) != (preset.image_size,) * 2:
        raise InputError(
            f"preset {preset.name!r} is sized for {preset.image_size}x{preset.image_size} "
            f"cameras, the dataset's are {image_shape[0]}x{image_shape[1]}; collect with "
            f"--image-size {preset.image_size}"
        )
    if preset.crop_size is not None:
        return (preset.crop_size, preset.crop_size)
    return tuple(int(s * 0.9) for s in image_shape)


def _saved_preset(saved: dict) -> dict:
    """A run's saved preset with the fields added to :class:`TrainingPreset` since it was
    saved set to their defaults, so runs started before resume unchanged."""
    defaults = {f.name: f.default for f in fields(TrainingPreset) if f.default is not MISSING}
    return {**defaults, **saved}


def _use_fused_kernel(optimizer: torch.optim.Optimizer, device: str) -> None:
    """Run LeRobot's Adam preset with torch's fused kernel where torch has one (CPU, CUDA).

    The per-tensor loop was a quarter of a ``cpu-small`` step on one CPU thread (55 ms of ~220
    for 4.6 M parameters; fused: 15 ms). The update is the same formula, rounded differently
    (parameters agree to ~1e-8 after 40 steps), so runs stay deterministic but are not
    bit-identical to checkpoints trained before this change. Set after a resume's
    ``load_state_dict``, which restores the saved groups' flags.
    """
    if torch.device(device).type not in ("cpu", "cuda") or not isinstance(
        optimizer, torch.optim.Adam | torch.optim.AdamW
    ):
        return
    for group in optimizer.param_groups:
        group["foreach"] = None
        group["fused"] = True
        for param in group["params"]:
            state = optimizer.state.get(param, {})
            if "step" in state:  # a resumed pre-fused run kept its step counters on the CPU
                state["step"] = state["step"].to(param.device, torch.float32)
    optimizer.defaults.update(foreach=None, fused=True)


def _batches(loader) -> Iterator[dict]:
    while True:
        yield from loader


def _memory_batches(
    chunks: InMemoryChunks, batch_size: int, rng: torch.Generator
) -> Iterator[dict]:
    """Shuffled full batches, a new permutation each epoch."""
    while True:
        perm = torch.randperm(len(chunks), generator=rng)
        for i in range(0, len(perm) - batch_size + 1, batch_size):
            yield chunks.batch(perm[i : i + batch_size])


def _save(out: Path, policy, preprocessor, postprocessor, state: dict, run: dict) -> None:
    """Write the checkpoint into ``out/.saving`` then move each file into place."""
    staging = out / ".saving"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    policy.save_pretrained(staging)
    preprocessor.save_pretrained(staging)
    postprocessor.save_pretrained(staging)
    torch.save(state, staging / STATE_FILE)
    (staging / RUN_FILE).write_text(json.dumps(run, indent=2))
    for item in staging.iterdir():
        os.replace(item, out / item.name)
    staging.rmdir()


def train(
    dataset: str | Path,
    out: str | Path,
    preset: TrainingPreset,
    *,
    backbone: str = "cnn",
    filters: str | Sequence[str] | None = None,
    resume: bool = False,
    device: str = "cpu",
    num_workers: int = 0,
    observations: str = "auto",
    data_path: str = "auto",
    progress: bool = True,
    on_step: Callable[[int, float], None] | None = None,
) -> Path:
    """Train on the dataset at ``dataset`` and write the checkpoint to ``out``; returns ``out``.

    ``observations`` picks the inputs (:data:`OBSERVATIONS`: image datasets train image
    policies without object state unless ``all``);
    ``filters`` keeps only matching episodes (``"mh"``, ``"worse"``, an operator, ...);
    ``resume`` continues from ``out``'s last checkpoint (same preset and data). ``on_step`` is
    called with (step, loss) after every optimizer step. ``data_path`` (:data:`DATA_PATHS`)
    picks where training windows come from: ``memory`` (:class:`InMemoryChunks`), ``loader``
    (LeRobot's ``DataLoader`` over ``delta_timestamps``, ``num_workers`` processes), or
    ``auto``: memory unless the decoded camera frames exceed ``MAX_IMAGE_BYTES``. Both give the
    same windows; their shuffles differ, so a run is reproducible within one path.
    """
    from lerobot.policies.factory import make_pre_post_processors
    from tqdm import tqdm

    from kdpe_gym.manipulation.datasets.lerobot_io import action_chunk_timestamps, open_dataset

    if backbone not in BACKBONES:
        raise ValueError(f"unknown backbone {backbone!r}; available: {list(BACKBONES)}")
    if data_path not in DATA_PATHS:
        raise ValueError(f"unknown data path {data_path!r}; choose one of {list(DATA_PATHS)}")
    root, out = Path(dataset), Path(out)
    has_state = (out / STATE_FILE).is_file()
    if has_state and not resume:
        raise FileExistsError(
            f"{out} already holds a training run; pass --resume to continue it or choose a "
            "new --out"
        )
    if resume and not has_state:
        raise FileNotFoundError(f"nothing to resume in {out} (no {STATE_FILE}); drop --resume")
    out.mkdir(parents=True, exist_ok=True)

    meta = dataset_meta(root)
    config = build_config(meta, preset, device, backbone, observations=observations)
    policy_class = _policy_class(backbone)
    image_keys = list(config.image_features)
    stamps = action_chunk_timestamps(
        preset.horizon, preset.n_obs_steps, int(meta.fps), image_keys=image_keys
    )
    if ENV_STATE_KEY not in config.input_features:
        stamps.pop(ENV_STATE_KEY, None)
    data = open_dataset(root, filters=filters, delta_timestamps=stamps)
    if len(data) < preset.batch_size:
        raise ValueError(
            f"the dataset has {len(data)} frames, fewer than one batch of {preset.batch_size}; "
            "collect more demonstrations or lower the batch size"
        )
    normalized = [k for k in config.input_features if not k.startswith(IMAGE_PREFIX)]
    stats = widen_min_max(meta.stats, [*normalized, ACTION_KEY], preset.min_range)
    run = {
        "preset": asdict(preset),
        "backbone": backbone,
        "dataset": str(root.resolve()),
        "filters": filters,
        "episodes": int(data.num_episodes),
        "frames": len(data),
    }

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(preset.seed)
        if resume:
            state = torch.load(out / STATE_FILE, weights_only=False)
            saved = _saved_preset(state["preset"])
            if saved != asdict(preset):
                changed = {
                    k: (saved.get(k), v) for k, v in asdict(preset).items() if saved.get(k) != v
                }
                detail = ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in changed.items())
                hint = (
                    "; the learning-rate schedule is fixed by the total steps, so a longer run "
                    "is a new run: train it into a new --out"
                    if "steps" in changed
                    else ""
                )
                raise InputError(
                    f"{out} was trained with other settings ({detail}); resume with the run's own "
                    f"preset and flags{hint}"
                )
            if state.get("backbone", "cnn") != backbone:
                raise InputError(
                    f"{out} was trained with --backbone {state.get('backbone', 'cnn')}, not "
                    f"{backbone}; resume with the same backbone"
                )
            policy = policy_class.from_pretrained(str(out))
            preprocessor, postprocessor = make_pre_post_processors(
                policy.config, pretrained_path=str(out)
            )
            torch.set_rng_state(state["torch_rng"])
        else:
            state = None
            policy = policy_class(config)
            preprocessor, postprocessor = make_pre_post_processors(config, dataset_stats=stats)
        policy.to(device)
        policy.train()
        optimizer = policy.config.get_optimizer_preset().build(policy.get_optim_params())
        lr_scheduler = policy.config.get_scheduler_preset().build(optimizer, preset.steps)
        loader_rng = torch.Generator().manual_seed(preset.seed)
        start = 0
        if state is not None:
            optimizer.load_state_dict(state["optimizer"])
            lr_scheduler.load_state_dict(state["lr_scheduler"])
            loader_rng.set_state(state["loader_rng"])
            start = int(state["step"])
        _use_fused_kernel(optimizer, device)
        if data_path == "auto":
            fits = not image_keys or image_bytes(data, image_keys) <= MAX_IMAGE_BYTES
            data_path = "memory" if fits else "loader"
        if data_path == "loader":
            loader = torch.utils.data.DataLoader(
                data,
                batch_size=preset.batch_size,
                shuffle=True,
                drop_last=True,
                generator=loader_rng,
                num_workers=num_workers,
            )
            batches = _batches(loader)
        else:
            keys = [k for k in config.input_features if k not in image_keys]
            chunks = InMemoryChunks(
                data, keys, preset.n_obs_steps, preset.horizon, image_keys=image_keys
            )
            batches = _memory_batches(chunks, preset.batch_size, loader_rng)
        bar = tqdm(total=preset.steps, initial=start, disable=not progress, desc="train")
        loss_value = math.nan
        for step in range(start, preset.steps):
            batch = preprocessor(next(batches))
            loss, _ = policy.forward(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 10.0)
            optimizer.step()
            lr_scheduler.step()
            loss_value = float(loss.detach())
            bar.set_postfix(loss=f"{loss_value:.4f}")
            bar.update(1)
            if on_step is not None:
                on_step(step + 1, loss_value)
            done = step + 1
            if done % preset.save_freq == 0 or done == preset.steps:
                payload = {
                    "step": done,
                    "preset": asdict(preset),
                    "backbone": backbone,
                    "optimizer": optimizer.state_dict(),
                    "lr_scheduler": lr_scheduler.state_dict(),
                    "loader_rng": loader_rng.get_state(),
                    "torch_rng": torch.get_rng_state(),
                    "loss": loss_value,
                }
                policy.eval()
                _save(out, policy, preprocessor, postprocessor, payload, {**run, "step": done})
                policy.train()
        bar.close()
    return out
