"""Train through LeRobot's own training loop: ``lerobot-train`` on a kdpe-gym dataset.

``kdpe-gym train --engine lerobot`` builds LeRobot's ``TrainPipelineConfig`` from a preset (the
same policy config as :mod:`kdpe_gym.manipulation.training.trainer`, but with policy types whose
processors
widen the statistics themselves: ``diffusion_min_range`` for the UNet, ``diffusion_transformer``
for the transformer), writes it as ``train_config.json`` and runs ``lerobot-train`` on it in a
subprocess. Everything LeRobot's loop brings comes with it: ``accelerate`` (multi-GPU with
``accelerate launch``, mixed precision), its checkpoint layout and its resume.

The output folder is LeRobot's run directory: ``checkpoints/<step>/pretrained_model`` (the
policy, its processors and ``train_config.json``), ``checkpoints/<step>/training_state`` and the
``checkpoints/last`` link. Every kdpe-gym loader accepts the run directory itself
(:func:`kdpe_gym.manipulation.policies.checkpoints.resolve_checkpoint`).

Two things differ from :mod:`kdpe_gym.manipulation.training.trainer`'s loop: LeRobot's dataloader
fetches
every window through ``delta_timestamps`` (slower on a CPU for low-dimensional data), and
LeRobot seeds the process's global generators itself (it runs in its own process here).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from kdpe_gym.manipulation.policies.checkpoints import RUN_LAST_POLICY
from kdpe_gym.manipulation.training.presets import TrainingPreset

TRAIN_CONFIG_FILE = "train_config.json"
PLUGIN_PACKAGE = "kdpe_gym.manipulation.policies"


def lerobot_train_config(
    dataset: str | Path,
    out: str | Path,
    preset: TrainingPreset,
    *,
    backbone: str = "cnn",
    filters: str | Sequence[str] | None = None,
    device: str = "cpu",
    num_workers: int = 0,
    observations: str = "auto",
) -> Any:
    """LeRobot's ``TrainPipelineConfig`` that trains ``preset`` on ``dataset`` into ``out``."""
    from lerobot.configs.default import DatasetConfig, WandBConfig
    from lerobot.configs.train import TrainPipelineConfig

    from kdpe_gym.manipulation.datasets.lerobot_io import filtered_episode_indices, read_marker
    from kdpe_gym.manipulation.training.trainer import build_config, dataset_meta

    root = Path(dataset)
    meta = dataset_meta(root)
    policy = build_config(meta, preset, device, backbone, observations=observations)
    episodes = None if filters is None else filtered_episode_indices(root, filters)
    if episodes is not None and not episodes:
        raise ValueError(f"no episode of {root} matches the filter(s) {filters}")
    if num_workers < 0:
        raise ValueError(f"num_workers must be >= 0, got {num_workers}")
    return TrainPipelineConfig(
        dataset=DatasetConfig(
            repo_id=read_marker(root)["repo_id"],
            root=str(root.resolve()),
            episodes=episodes,
            video_backend="pyav",
        ),
        policy=policy,
        output_dir=Path(out),
        job_name=f"kdpe_gym_{preset.name}_{backbone}",
        seed=preset.seed,
        num_workers=num_workers,
        persistent_workers=num_workers > 0,
        batch_size=preset.batch_size,
        steps=preset.steps,
        log_freq=max(1, min(200, preset.steps // 20)),
        save_freq=preset.save_freq,
        wandb=WandBConfig(enable=False),
    )


def lerobot_train_command(config_file: str | Path, *, resume: bool = False) -> list[str]:
    """The ``lerobot-train`` command line that runs (or resumes) ``config_file``."""
    command = [
        sys.executable,
        "-m",
        "lerobot.scripts.lerobot_train",
        f"--policy.discover_packages_path={PLUGIN_PACKAGE}",
        f"--config_path={config_file}",
    ]
    if resume:
        command.append("--resume=true")
    return command


def train_with_lerobot(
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
) -> Path:
    """Run ``lerobot-train`` for ``preset`` on ``dataset``; returns the final checkpoint folder
    (``out/checkpoints/last/pretrained_model``).

    ``resume`` continues ``out``'s last checkpoint with LeRobot's resume (``preset.steps`` may
    be raised to train further).
    """
    out = Path(out)
    last = out / RUN_LAST_POLICY
    if resume:
        config_file = last / TRAIN_CONFIG_FILE
        if not config_file.is_file():
            raise FileNotFoundError(
                f"nothing to resume in {out} (no {RUN_LAST_POLICY / TRAIN_CONFIG_FILE}); "
                "drop --resume"
            )
        command = [*lerobot_train_command(config_file, resume=True), f"--steps={preset.steps}"]
        _run(command)
        return last
    if out.exists():
        raise FileExistsError(
            f"{out} already exists; pass --resume to continue its run or choose a new --out"
        )
    config = lerobot_train_config(
        dataset,
        out,
        preset,
        backbone=backbone,
        filters=filters,
        device=device,
        num_workers=num_workers,
        observations=observations,
    )
    with tempfile.TemporaryDirectory(prefix="kdpe_gym_lerobot_train_") as scratch:
        config.save_pretrained(scratch)
        _run(lerobot_train_command(Path(scratch) / TRAIN_CONFIG_FILE))
    return last


def _run(command: list[str]) -> None:
    env = dict(os.environ)
    env.setdefault("HF_HUB_OFFLINE", "1")
    print("running:", " ".join(command), flush=True)
    code = subprocess.call(command, env=env)
    if code != 0:
        raise RuntimeError(f"lerobot-train exited with {code}: {' '.join(command)}")
