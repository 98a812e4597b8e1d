"""Training-step and sampling cost of image policies: the compact encoder vs LeRobot's ResNet-18.

Trains the ``cpu-image`` preset twice on an image dataset, side by side in one process — with
its compact camera encoder and with LeRobot's ResNet-18 in its place (everything else equal:
UNet, batch, crop, optimizer) — for ``--warmup`` + ``--steps`` steps each through
``kdpe_gym.manipulation.training.trainer.train``, on each of ``--data-paths`` (``memory``: frames
decoded once
and windowed in memory; ``loader``: LeRobot's DataLoader decoding every sample, in-process unless
``--num-workers``), and times every step after the warm-up. It also times the DataLoader alone
and, on each checkpoint, the sampling of one population (``--population`` trajectories, DDIM
with 10 steps) for one observation. Prints a Markdown table of medians; wall seconds and this
process's CPU seconds (the CPU column is what an otherwise idle core would take on one thread).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/image_policy.py --dataset runs/img/lift_ph
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import torch

from kdpe_gym.manipulation.training.presets import TrainingPreset, get_preset

Clock = tuple[float, float]


def _now() -> Clock:
    return time.perf_counter(), time.process_time()


def _median_intervals(stamps: list[Clock]) -> Clock:
    """Median (wall, CPU) seconds between consecutive time stamps."""
    walls = [b[0] - a[0] for a, b in itertools.pairwise(stamps)]
    cpus = [b[1] - a[1] for a, b in itertools.pairwise(stamps)]
    return statistics.median(walls), statistics.median(cpus)


def data_seconds(dataset: Path, preset: TrainingPreset, batches: int) -> Clock:
    """Median (wall, CPU) seconds to fetch one training batch through LeRobot's DataLoader."""
    from kdpe_gym.contracts.features import OBS_ENV_STATE
    from kdpe_gym.manipulation.datasets.lerobot_io import action_chunk_timestamps, open_dataset
    from kdpe_gym.manipulation.training.trainer import build_config, dataset_meta

    meta = dataset_meta(dataset)
    config = build_config(meta, preset, "cpu", observations="image")
    stamps = action_chunk_timestamps(
        preset.horizon, preset.n_obs_steps, int(meta.fps), image_keys=list(config.image_features)
    )
    stamps.pop(OBS_ENV_STATE, None)
    data = open_dataset(dataset, delta_timestamps=stamps)
    loader = torch.utils.data.DataLoader(
        data,
        batch_size=preset.batch_size,
        shuffle=True,
        drop_last=True,
        generator=torch.Generator().manual_seed(0),
    )
    times, it = [_now()], iter(loader)
    while len(times) <= batches:
        try:
            next(it)
        except StopIteration:
            it = iter(loader)
            continue
        times.append(_now())
    return _median_intervals(times)


def sample_seconds(checkpoint: Path, population: int, repeats: int) -> Clock:
    """Median (wall, CPU) seconds to sample ``population`` trajectories for one observation."""
    from kdpe_gym.manipulation.wrappers.sampler import (
        DiffusionPopulationSampler,
        decision_generator,
    )

    sampler = DiffusionPopulationSampler.from_pretrained(checkpoint, "DDIM", 10)
    g = torch.Generator().manual_seed(0)
    steps = sampler.n_obs_steps
    observation = {
        key: torch.rand(1, steps, *shape, generator=g)
        for key, shape in sampler.input_features.items()
    }
    sampler.sample(observation, population, decision_generator(0, 0))  # warm-up
    times = [_now()]
    for i in range(repeats):
        sampler.sample(observation, population, decision_generator(0, i + 1))
        times.append(_now())
    return _median_intervals(times)


def train_seconds(
    dataset: Path, out: Path, preset: TrainingPreset, warmup: int, num_workers: int, data_path: str
) -> Clock:
    """Median (wall, CPU) seconds of the training steps after the first ``warmup``."""
    from kdpe_gym.manipulation.training.trainer import train

    stamps: list[Clock] = []
    train(
        dataset,
        out,
        preset,
        observations="image",
        num_workers=num_workers,
        data_path=data_path,
        progress=False,
        on_step=lambda step, loss: stamps.append(_now()),
    )
    return _median_intervals(stamps[warmup - 1 :])


def parameters(checkpoint: Path) -> tuple[int, int]:
    """(camera-encoder, total) parameters of a checkpoint."""
    from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler

    model = DiffusionPopulationSampler.from_pretrained(checkpoint).policy.diffusion
    count = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    return count(model.rgb_encoder), count(model)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", type=Path, required=True, help="image dataset, 84x84")
    parser.add_argument("--steps", type=int, default=20, help="timed steps per encoder")
    parser.add_argument("--warmup", type=int, default=3, help="untimed first steps")
    parser.add_argument("--batch-size", type=int, help="default: the preset's (64)")
    parser.add_argument("--num-workers", type=int, default=0, help="DataLoader workers")
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--sample-repeats", type=int, default=10)
    parser.add_argument("--encoders", default="compact,resnet")
    parser.add_argument(
        "--data-paths", default="memory,loader", help="comma-separated: memory, loader"
    )
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args()
    if args.warmup < 1 or args.steps < 1:
        parser.error("--warmup and --steps must be >= 1")
    torch.set_num_threads(args.threads)

    base = get_preset("cpu-image")
    total = args.warmup + args.steps
    rows = []
    with tempfile.TemporaryDirectory(prefix="kdpe_image_policy_") as scratch:
        for encoder, path in itertools.product(
            args.encoders.split(","), args.data_paths.split(",")
        ):
            preset = base.with_overrides(
                image_encoder=encoder, steps=total, save_freq=total, batch_size=args.batch_size
            )
            out = Path(scratch) / f"{encoder}_{path}"
            step = train_seconds(args.dataset, out, preset, args.warmup, args.num_workers, path)
            sample = sample_seconds(out, args.population, args.sample_repeats)
            rows.append((encoder, path, *parameters(out), *step, *sample))
        data = data_seconds(args.dataset, preset, args.steps)

    print(
        f"batch {preset.batch_size}, {args.steps} timed steps after {args.warmup}, "
        f"torch threads {args.threads}, DataLoader workers {args.num_workers}; medians"
    )
    print(
        "| encoder | data path | encoder params | total params | train s/step (wall) "
        "| train s/step (CPU) "
        f"| sample N={args.population} DDIM 10, ms (wall) | ms (CPU) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for encoder, path, enc, tot, wall, cpu, s_wall, s_cpu in rows:
        print(
            f"| {encoder} | {path} | {enc / 1e6:.2f} M | {tot / 1e6:.2f} M | {wall:.3f} "
            f"| {cpu:.3f} | {s_wall * 1e3:.0f} | {s_cpu * 1e3:.0f} |"
        )
    print(
        f"LeRobot DataLoader alone (in-process): {data[0]:.3f} s/batch wall, "
        f"{data[1]:.3f} s/batch CPU"
    )


if __name__ == "__main__":
    main()
