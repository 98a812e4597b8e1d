"""What the visualizer costs per decision: scoring, logging to a .rrd file, and the static PNG.

Prints a Markdown table of median milliseconds over ``--repeats`` runs for populations of
N trajectories (horizon 16, D = 10), and the recording's bytes per logged decision. The
rollout's own cost (sampling, simulation, rendering) is the policy's and the env's, measured by
``benchmarks/policy.py`` and ``benchmarks/envs.py``.

    python benchmarks/viz.py [--sizes 16 100 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from kdpe_gym.geometry import matrix_to_rotation_6d, so3_exp
from kdpe_gym.viz import Panel, PopulationView, decision_png, log_population, score_population


def make_view(n: int, seed: int = 0) -> PopulationView:
    """A decision of N reach trajectories around two end points (horizon 16, executed 1..8)."""
    rng = np.random.default_rng(seed)
    ends = np.array([[0.1, 0.0, 0.85], [-0.1, 0.1, 0.9]])[rng.integers(0, 2, n)]
    ends = ends + rng.normal(0, 0.02, (n, 3))
    alpha = np.linspace(0, 1, 16)[None, :, None]
    positions = np.array([0.0, 0.0, 1.0]) + alpha * (ends[:, None] - [0.0, 0.0, 1.0])
    rotvec = np.array([np.pi, 0, 0]) + rng.normal(0, 0.05, (n, 16, 3))
    rot6d = np.asarray(matrix_to_rotation_6d(so3_exp(rotvec)))
    grip = np.where(np.arange(16) >= 8, 1.0, -1.0)[None, :, None].repeat(n, 0)
    actions = np.concatenate([positions, rot6d, grip], axis=-1)
    return PopulationView(actions=actions, executed=slice(1, 9), index=0, method="kdpe")


def median_ms(fn, repeats: int) -> float:
    """Median wall milliseconds of ``fn()`` over ``repeats`` calls (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 100, 1000])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| N | score kdpe (ms) | score tr-kdpe (ms) | log_population (ms) | bytes/decision "
          "| decision_png (ms) |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            view = make_view(n)
            scores = score_population(view, "kdpe")
            kdpe = median_ms(lambda v=view: score_population(v, "kdpe"), args.repeats)
            trk = median_ms(lambda v=view: score_population(v, "tr-kdpe"), args.repeats)
            path = Path(tmp) / f"n{n}.rrd"
            rec = rr.RecordingStream("kdpe_gym_benchmark")
            rec.save(path)
            step = iter(range(10**9))

            def log(rec=rec, view=view, scores=scores, step=step) -> None:
                rec.set_time("env_step", sequence=next(step))
                log_population(rec, "world/population", view, scores)

            logged = median_ms(log, args.repeats)
            rec.flush()
            rec.disconnect()
            size = path.stat().st_size / (args.repeats + 1)
            png = Path(tmp) / f"n{n}.png"
            drawn = median_ms(
                lambda v=view, s=scores, p=png: decision_png(p, v, [Panel("kdpe", s, 0)]),
                max(1, args.repeats // 2),
            )
            print(f"| {n} | {kdpe:.2f} | {trk:.2f} | {logged:.2f} | {size:,.0f} | {drawn:.0f} |")


if __name__ == "__main__":
    main()
