"""Scripted-expert quality and collection throughput, printed as Markdown tables.

Expert table: for each task and profile, the time limit, the success rate of the scripted
expert over ``--seeds`` seeds (mh operators take turns by seed), the mean episode length and the
mean jerk of the commanded position over the successful episodes.

Throughput: demonstrations per minute of ``kdpe-gym collect`` end to end (rollouts, staging,
LeRobot dataset writing, video encoding), low-dim and with two 84×84 cameras.

    MUJOCO_GL=egl .venv/bin/python benchmarks/collection.py --seeds 100
    MUJOCO_GL=egl .venv/bin/python benchmarks/collection.py --skip-experts --demos 10
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def expert_row(task: str, profile: str, seeds: int) -> dict[str, float]:
    """Success rate, mean length and mean jerk of one task/profile over ``seeds`` seeds."""
    from kdpe_gym.manipulation.datasets.experts.operators import operators
    from kdpe_gym.manipulation.datasets.experts.rollout import default_horizon, make_env, run_expert
    from kdpe_gym.manipulation.datasets.quality import mean_jerk

    horizon = default_horizon(task, profile)
    env = make_env(task, horizon=horizon)
    team = operators(profile)
    successes, lengths, jerks = 0, [], []
    start = time.perf_counter()
    try:
        for seed in range(seeds):
            rollout = run_expert(env, task, team[seed % len(team)], seed)
            if rollout.success:
                successes += 1
                lengths.append(len(rollout))
                jerks.append(mean_jerk(rollout.actions[:, :3]))
    finally:
        env.close()
    return {
        "success": successes / seeds,
        "length": float(np.mean(lengths)) if lengths else float("nan"),
        "jerk": float(np.mean(jerks)) if jerks else float("nan"),
        "seconds": time.perf_counter() - start,
        "horizon": horizon,
    }


def throughput(task: str, demos: int, images: bool) -> float:
    """Demonstrations per minute of a full ``collect`` run (ph profile)."""
    from kdpe_gym.manipulation.datasets.collect import CollectionConfig, collect

    with tempfile.TemporaryDirectory() as tmp:
        config = CollectionConfig(task=task, profile="ph", episodes=demos, images=images)
        start = time.perf_counter()
        collect(config, Path(tmp) / "ds", progress=False)
        elapsed = time.perf_counter() - start
    return demos / elapsed * 60.0


def main() -> None:
    """Parse arguments, run the measurements, print the tables."""
    from kdpe_gym.manipulation.datasets.experts import tasks_with_experts

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=tasks_with_experts())
    parser.add_argument("--profiles", nargs="+", default=["ph", "mh"])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--demos", type=int, default=10, help="demos per throughput run")
    parser.add_argument("--skip-experts", action="store_true")
    parser.add_argument("--skip-throughput", action="store_true")
    args = parser.parse_args()

    if not args.skip_experts:
        print(
            f"| task | profile | horizon | success ({args.seeds} seeds) | mean length "
            "| mean jerk (m/s³) | wall time (s) |"
        )
        print("|---|---|---|---|---|---|---|")
        for task in args.tasks:
            for profile in args.profiles:
                row = expert_row(task, profile, args.seeds)
                print(
                    f"| {task} | {profile} | {row['horizon']} | {row['success']:.0%} "
                    f"| {row['length']:.0f} "
                    f"| {row['jerk']:.1f} | {row['seconds']:.0f} |",
                    flush=True,
                )
    if not args.skip_throughput:
        print()
        print(f"Demonstrations per minute, `collect` end to end, ph, {args.demos} demos per run:")
        print()
        print("| task | low-dim | two 84×84 cameras |")
        print("|---|---|---|")
        for task in args.tasks:
            low = throughput(task, args.demos, images=False)
            cams = throughput(task, args.demos, images=True)
            print(f"| {task} | {low:.1f} | {cams:.1f} |", flush=True)


if __name__ == "__main__":
    main()
