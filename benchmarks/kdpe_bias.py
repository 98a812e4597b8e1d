"""KDPE's displacement bias on a checkpoint: rollouts with the diagnostic, and a probe over
population size and position bandwidth (the displacement-bias experiments (a) and (c)).

``rollout`` runs each method on the same env seeds and diffusion noise (the benchmark's
protocol: seeds ``base_seed + i``, noise from ``decision_generator``) and prints, per method,
the success rate with its Wilson interval, the paired comparison with DP (difference, b / c,
exact McNemar p, bootstrap interval) and the displacement diagnostic of its decisions: mean
normalised rank (0 = the pick moves least, 0.5 = no preference), the share of picks among the
population's least-moving quarter, and the median of pick displacement / population median.

``probe`` drives DP rollouts and, at every decision, asks each selector which member it would
pick for populations of the first N members (N in ``--sizes``) under each σ_pos in
``--bandwidths``, on the very same populations, and prints the diagnostic per
(selector, N, σ_pos): the bias as a function of population size and bandwidth, with the
visited states held fixed.

Both write one JSON line per episode to ``--out`` (rewritten atomically after each episode)
and resume from it: rerunning the same command skips the episodes already there.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 python benchmarks/kdpe_bias.py rollout \
        --checkpoint runs/main/checkpoints/lift_mh --methods dp kdpe kdpe-dir \
        --episodes 20 --population 16 --max-steps 500 --out runs/bias/rollout.jsonl
    MUJOCO_GL=egl OMP_NUM_THREADS=1 python benchmarks/kdpe_bias.py probe \
        --checkpoint runs/main/checkpoints/lift_mh --episodes 10 --sizes 16 64 \
        --bandwidths 0.01 0.025 0.05 0.1 --max-steps 500 --out runs/bias/probe.jsonl
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

METHOD_NAMES = ("dp", "kdpe", "kdpe-dir", "tr-kdpe", "kdpe-ood")


def load_rows(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def save_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))
    os.replace(tmp, path)


def _make_env(task: str, max_steps: int):
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the env ids)

    return gym.make(f"kdpe_gym/{task}-v0", obs_mode="low_dim", max_episode_steps=max_steps)


class _RecordingSelector:
    """Wraps a selector and keeps the last population it was shown (the executed slices)."""

    def __init__(self, inner, first: int | None = None) -> None:
        self.inner = inner
        self.first = first
        self.population = None

    def select(self, population, generator=None):
        from kdpe_gym.selection import Selection

        self.population = population
        if self.first is None:
            return self.inner.select(population, generator=generator)
        choice = self.inner.select(population[: self.first], generator=generator)
        return Selection(index=choice.index, scores=choice.scores, method=choice.method)


def run_episode(env, policy, seed: int, on_decision=None) -> dict[str, Any]:
    """One episode; success at any step counts (the thesis' rule)."""
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    success = bool(info.get("is_success", False))
    steps = 0
    while True:
        decisions = len(policy.records)
        action = policy.act(obs)
        if on_decision is not None and len(policy.records) > decisions:
            on_decision(obs, policy.records[-1])
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        success = success or bool(info.get("is_success", False))
        if terminated or truncated:
            return {"success": success, "steps": steps}


def run_rollouts(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Experiment (a): each method on the same seeds, with the per-decision diagnostic."""
    from tqdm import tqdm

    from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
    from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler
    from kdpe_gym.selection import Bandwidths, make_selector

    out = Path(args.out)
    rows = load_rows(out)
    done = {(r["method"], r["env_seed"]) for r in rows}
    sampler = DiffusionPopulationSampler.from_pretrained(args.checkpoint, "DDIM", args.ddim_steps)
    env = _make_env(args.task, args.max_steps)
    bandwidths = Bandwidths(pos=args.bandwidth_pos)
    plan = [
        (m, args.base_seed + i)
        for i in range(args.episodes)
        for m in args.methods
        if (m, args.base_seed + i) not in done
    ]
    try:
        for method, seed in tqdm(plan, desc="rollouts", unit="episode", dynamic_ncols=True):
            policy = SelectionPolicy(
                sampler,
                make_selector(method, bandwidths=bandwidths, seed=0),
                population_size=args.population,
                seed=seed,
            )
            start = time.perf_counter()
            result = run_episode(env, policy, seed)
            summaries = [r.summary() for r in policy.records]
            rows.append(
                {
                    "method": method,
                    "column": f"{args.task} {args.label}",
                    "env_seed": seed,
                    "repeat": 0,
                    **result,
                    "population": args.population,
                    "bandwidth_pos": args.bandwidth_pos,
                    "max_steps": args.max_steps,
                    "wall_time": time.perf_counter() - start,
                    "normalized_ranks": [s["displacement_rank_normalized"] for s in summaries],
                    "ratios": [
                        s["displacement_chosen"] / s["displacement_median"]
                        if s["displacement_median"]
                        else None
                        for s in summaries
                    ],
                    "medians": [s["displacement_median"] for s in summaries],
                }
            )
            save_rows(out, rows)
    finally:
        env.close()
    return rows


def run_probe(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Experiment (c): on DP's visited states, every selector's pick for each (N, σ_pos)."""
    from tqdm import tqdm

    from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
    from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler
    from kdpe_gym.selection import Bandwidths, displacement_diagnostic, make_selector

    out = Path(args.out)
    rows = load_rows(out)
    done = {r["env_seed"] for r in rows}
    sizes = sorted(args.sizes)
    sampler = DiffusionPopulationSampler.from_pretrained(args.checkpoint, "DDIM", args.ddim_steps)
    env = _make_env(args.task, args.max_steps)
    selectors = {
        (name, sigma): make_selector(name, bandwidths=Bandwidths(pos=sigma))
        for name in args.selectors
        for sigma in args.bandwidths
    }
    seeds = [args.base_seed + i for i in range(args.episodes) if args.base_seed + i not in done]
    try:
        for seed in tqdm(seeds, desc="probe", unit="episode", dynamic_ncols=True):
            recorder = _RecordingSelector(make_selector("dp", seed=0), first=args.drive_size)
            policy = SelectionPolicy(sampler, recorder, population_size=sizes[-1], seed=seed)
            picks: dict[str, list[float | None]] = defaultdict(list)

            def probe(obs, record, recorder=recorder, picks=picks) -> None:
                population = recorder.population.cpu().numpy()
                eef = np.asarray(obs["robot0_eef_pos"], dtype=np.float64)
                for n in sizes:
                    sub = population[:n]
                    for (name, sigma), selector in selectors.items():
                        index = int(selector.select(sub).index)
                        diag = displacement_diagnostic(sub, eef, index)
                        key = f"{name}|{n}|{sigma}"
                        picks[key].append(float(diag.normalized_rank))
                        picks[key + "|ratio"].append(
                            float(diag.ratio) if np.isfinite(diag.ratio) else None
                        )

            result = run_episode(env, policy, seed, on_decision=probe)
            rows.append({"env_seed": seed, **result, "picks": dict(picks)})
            save_rows(out, rows)
    finally:
        env.close()
    return rows


def _diagnostic_cells(ranks: list[float | None], ratios: list[float | None]) -> str:
    r = np.array([x for x in ranks if x is not None], dtype=float)
    q = np.array([x for x in ratios if x is not None], dtype=float)
    if r.size == 0:
        return "– | – | –"
    return f"{r.mean():.3f} | {100 * np.mean(r < 0.25):.0f} % | {np.median(q):.2f}"


def _short_pick_cells(rows: list[dict[str, Any]]) -> str:
    """Shares of decisions whose pick moves less than 1 cm and 2 cm (displacement = ratio x the
    population's median, per decision): does a selector pick members that barely move?"""
    moves = np.array(
        [
            ratio * median
            for r in rows
            for ratio, median in zip(r["ratios"], r["medians"], strict=True)
            if ratio is not None
        ],
        dtype=float,
    )
    if moves.size == 0:
        return "– | –"
    return f"{100 * np.mean(moves < 0.01):.1f} % | {100 * np.mean(moves < 0.02):.1f} %"


def rollout_table(rows: list[dict[str, Any]]) -> str:
    """Success, paired comparison with DP, and the diagnostic per method (Markdown)."""
    from kdpe_gym.statistics import paired_comparison, wilson_interval

    methods = [m for m in METHOD_NAMES if any(r["method"] == m for r in rows)]
    lines = [
        "| method | success | Wilson 95 % | Δ vs DP [bootstrap 95 %] | b / c | McNemar p | "
        "decisions | mean norm. rank | picks in lowest quarter | median pick / pop. median |"
        " picks moving < 1 cm | < 2 cm | mean steps |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for method in methods:
        mine = [r for r in rows if r["method"] == method]
        k, n = sum(r["success"] for r in mine), len(mine)
        lo, hi = wilson_interval(k, n)
        paired = "–"
        bc = p = "–"
        if method != "dp" and any(r["method"] == "dp" for r in rows):
            cmp = paired_comparison(rows, method, "dp", resamples=10_000, seed=0)
            paired = (
                f"{100 * cmp.difference:+.0f} [{100 * cmp.interval[0]:+.0f}, "
                f"{100 * cmp.interval[1]:+.0f}]"
            )
            bc, p = f"{cmp.b} / {cmp.c}", f"{cmp.p_value:.3g}"
        ranks = [x for r in mine for x in r["normalized_ranks"]]
        ratios = [x for r in mine for x in r["ratios"]]
        lines.append(
            f"| {method} | {k}/{n} ({100 * k / n:.0f} %) | [{100 * lo:.0f}, {100 * hi:.0f}] | "
            f"{paired} | {bc} | {p} | {len(ranks)} | {_diagnostic_cells(ranks, ratios)} | "
            f"{_short_pick_cells(mine)} | {np.mean([r['steps'] for r in mine]):.0f} |"
        )
    return "\n".join(lines)


def probe_table(rows: list[dict[str, Any]]) -> str:
    """The diagnostic per (selector, N, σ_pos) on DP's visited states (Markdown)."""
    keys = sorted(
        {k for r in rows for k in r["picks"] if not k.endswith("|ratio")},
        key=lambda k: (k.split("|")[0], int(k.split("|")[1]), float(k.split("|")[2])),
    )
    lines = [
        "| selector | N | σ_pos (m) | decisions | mean norm. rank | picks in lowest quarter | "
        "median pick / pop. median |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for key in keys:
        name, n, sigma = key.split("|")
        ranks = [x for r in rows for x in r["picks"].get(key, [])]
        ratios = [x for r in rows for x in r["picks"].get(key + "|ratio", [])]
        lines.append(
            f"| {name} | {n} | {sigma} | {len(ranks)} | {_diagnostic_cells(ranks, ratios)} |"
        )
    successes = sum(r["success"] for r in rows)
    lines.append("")
    lines.append(f"DP (driving) episodes: {len(rows)}, successes {successes}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="mode", required=True)
    for mode in ("rollout", "probe"):
        p = sub.add_parser(mode)
        p.add_argument("--checkpoint", required=True)
        p.add_argument("--task", default="Lift")
        p.add_argument("--label", default="mh", help="column label after the task name")
        p.add_argument("--episodes", type=int, default=20)
        p.add_argument("--base-seed", type=int, default=100_000)
        p.add_argument("--max-steps", type=int, default=500)
        p.add_argument("--ddim-steps", type=int, default=10)
        p.add_argument("--threads", type=int, default=1)
        p.add_argument("--out", required=True, help="JSONL file (resumed when it exists)")
        p.add_argument("--table-only", action="store_true", help="print the table of --out")
    rollout = sub.choices["rollout"]
    rollout.add_argument("--methods", nargs="+", default=["dp", "kdpe", "kdpe-dir"])
    rollout.add_argument("--population", type=int, default=16)
    rollout.add_argument("--bandwidth-pos", type=float, default=0.05)
    probe = sub.choices["probe"]
    probe.add_argument("--sizes", type=int, nargs="+", default=[16, 64])
    probe.add_argument("--bandwidths", type=float, nargs="+", default=[0.01, 0.025, 0.05, 0.1])
    probe.add_argument("--selectors", nargs="+", default=["kdpe", "kdpe-dir", "tr-kdpe"])
    probe.add_argument(
        "--drive-size", type=int, default=16, help="DP picks among the first this many members"
    )
    args = parser.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    if args.mode == "rollout":
        rows = load_rows(Path(args.out)) if args.table_only else run_rollouts(args)
        print(rollout_table(rows))
    else:
        rows = load_rows(Path(args.out)) if args.table_only else run_probe(args)
        print(probe_table(rows))


if __name__ == "__main__":
    main()
