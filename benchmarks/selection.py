"""Median time per selection for each selector, N in {10, 100, 1000}, T = 8, D = 10.

Prints a Markdown table (CPU, and CUDA when present). All selectors are timed side by side in
one run on the same populations, so their ratios are comparable even on a noisy machine.

    python benchmarks/selection.py [--sizes 10 100 1000] [--repeats 50] [--threads 2]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from kdpe_gym.geometry import matrix_to_rotation_6d, so3_exp
from kdpe_gym.selection import (
    KDPEOODSelector,
    KDPESelector,
    Selector,
    TrKDPESelector,
    UniformSelector,
)


def make_population(n: int, steps: int, seed: int) -> np.ndarray:
    """A (N, T, 10) population of pos | rot6d | gripper trajectories around two modes."""
    rng = np.random.default_rng(seed)
    mode = rng.integers(0, 2, size=n)
    centers = np.array([[0.1, 0.0, 0.9], [-0.1, 0.2, 1.0]])
    pos = centers[mode][:, None, :] + rng.normal(0, 0.02, (n, steps, 3))
    rotvec = np.array([np.pi, 0, 0]) + rng.normal(0, 0.1, (n, steps, 3))
    rot6d = matrix_to_rotation_6d(so3_exp(rotvec))
    grip = np.where(mode, 1.0, -1.0)[:, None, None] + rng.normal(0, 0.05, (n, steps, 1))
    return np.concatenate([pos, rot6d, grip], axis=-1)


def median_ms(selector: Selector, population, repeats: int, device: str) -> float:
    """Median wall time of ``selector.select`` in milliseconds (device synchronised)."""
    selector.select(population)  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        selector.select(population)
        if device == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    selectors: list[Selector] = [
        UniformSelector(seed=0),
        KDPESelector(),
        KDPEOODSelector(),
        TrKDPESelector(),
    ]
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    print(
        f"Selection time, median of {args.repeats} (ms); T={args.steps}, D=10, "
        f"torch {torch.__version__}, {args.threads} CPU threads"
    )
    print()
    print("| device | N | " + " | ".join(s.name for s in selectors) + " |")
    print("|---|---:|" + "---:|" * len(selectors))
    for device in devices:
        for n in args.sizes:
            pop = make_population(n, args.steps, seed=n)
            population = pop if device == "cpu" else torch.tensor(pop, device=device)
            row = [median_ms(s, population, args.repeats, device) for s in selectors]
            print(f"| {device} | {n} | " + " | ".join(f"{t:.3f}" for t in row) + " |")


if __name__ == "__main__":
    main()
