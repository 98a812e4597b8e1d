"""Grasp success of the planner's first choice under other ranking rules, on the same candidates.

For every split and env seed ``S … S+E-1`` of ``kdpe_gym/GraspPartialView-v0``, the partial
view and the oracle plan once with ranking by score alone (``min_depth=0``, no truncation);
each rule below then picks its first choice from those candidates, and every distinct pick is
executed in the same scene (reset with the same seed), so the rules are compared paired, on one
set of plans:

- ``min_depth=D``: candidates whose ``depth`` is at least D rank first, each tier by score (the
  planner's rule, :func:`kdpe_gym.grasping.planner.rank_tier`); D = 0 is ranking by score;
- ``w_depth=W``: ranking by the score with the depth weight W instead of 0.25.

The default seeds (300000 on) are kept apart from the grasp benches' (0 on, 100000 on): the
planner's ``min_depth`` was chosen on this script's output. Records are appended to
``OUT/records.jsonl`` as scenes finish (a rerun skips those already there); the table prints
successes per rule and split.

    MUJOCO_GL=egl python benchmarks/planner_ranking.py [--episodes 50] [--start 300000]
        [--splits train holdout_views holdout_models] [--workers 2] [--out runs/planner_ranking]
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

MIN_DEPTHS = (0.0, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
W_DEPTHS = (0.5, 1.0)
DEFAULT_W_DEPTH = 0.25
METHODS = ("partial", "oracle")


def rule_picks(depths: list[float], scores: list[float]) -> dict[str, int]:
    """Index of each rule's first choice among candidates given by score order."""
    from kdpe_gym.grasping import PlannerConfig
    from kdpe_gym.grasping.planner import rank_tier

    order = range(len(scores))
    picks = {}
    for d in MIN_DEPTHS:
        cfg = PlannerConfig(min_depth=d)
        picks[f"min_depth={d}"] = min(
            order, key=lambda i: (rank_tier(depths[i], cfg), -scores[i], i)
        )
    for w in W_DEPTHS:
        shifted = [s + (w - DEFAULT_W_DEPTH) * dp for s, dp in zip(scores, depths, strict=True)]
        picks[f"w_depth={w}"] = min(order, key=lambda i: (-shifted[i], i))
    return picks


def _run_chunk(args: tuple[str, list[int]]) -> list[dict[str, Any]]:
    split, seeds = args
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)
    from kdpe_gym.grasping import OracleGrasp, PartialViewGrasp, PlannerConfig

    env = gym.make("kdpe_gym/GraspPartialView-v0", split=split)
    by_score = replace(PlannerConfig(), min_depth=0.0, max_candidates=10**9)
    agents = {"partial": PartialViewGrasp(by_score), "oracle": OracleGrasp(env, by_score)}
    out = []
    for seed in seeds:
        for method in METHODS:
            agent = agents[method]
            obs, info = env.reset(seed=seed)
            agent.reset(seed=seed, info=info)
            agent.act(obs)
            cands = agent.candidates
            picks = rule_picks([c.depth for c in cands], [c.score for c in cands]) if cands else {}
            outcomes = {}
            for i in sorted(set(picks.values())):
                env.reset(seed=seed)
                *_, final = env.step(cands[i].action())
                outcomes[i] = final["outcome"]
            out.append(
                {
                    "split": split,
                    "env_seed": seed,
                    "method": method,
                    "outcome": {rule: outcomes[i] for rule, i in picks.items()},
                    "depth": {rule: cands[i].depth for rule, i in picks.items()},
                }
            )
    env.close()
    return out


def table(records: list[dict[str, Any]], splits: list[str]) -> str:
    """Successes per rule, method and split (Markdown)."""
    rules = [f"min_depth={d}" for d in MIN_DEPTHS] + [f"w_depth={w}" for w in W_DEPTHS]
    lines = [
        "| method | rule | " + " | ".join(splits) + " | all |",
        "|---|---|" + "---:|" * (len(splits) + 1),
    ]
    for method in METHODS:
        for rule in rules:
            cells = []
            for split in [*splits, None]:
                rs = [r for r in records if r["method"] == method and split in (None, r["split"])]
                wins = sum(r["outcome"].get(rule) == "success" for r in rs)
                cells.append(f"{wins}/{len(rs)}")
            lines.append(f"| {method} | {rule} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=50, help="scenes per split")
    parser.add_argument("--start", type=int, default=300000, help="first env seed")
    parser.add_argument("--splits", nargs="+", default=["train", "holdout_views", "holdout_models"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=10, help="scenes per worker task")
    parser.add_argument("--out", type=Path, default=Path("runs/planner_ranking"))
    args = parser.parse_args()
    if args.episodes < 1 or args.workers < 1 or args.chunk < 1:
        parser.error("--episodes, --workers and --chunk must be at least 1")

    from kdpe_gym.benchmark.store import ResultStore, RunDirectoryError

    args.out.mkdir(parents=True, exist_ok=True)
    store = ResultStore(args.out)
    store.drop_torn_tail()  # a run killed mid-write: those scenes run again
    try:
        records = store.records()
    except RunDirectoryError as err:  # a line before the last is not JSON
        raise SystemExit(f"{err}; move the file away") from None
    done = {(r["split"], r["env_seed"]) for r in records}
    tasks = []
    for split in args.splits:
        todo = [s for s in range(args.start, args.start + args.episodes) if (split, s) not in done]
        tasks += [(split, todo[i : i + args.chunk]) for i in range(0, len(todo), args.chunk)]
    from tqdm import tqdm

    with ProcessPoolExecutor(args.workers) as pool:
        for chunk in tqdm(pool.map(_run_chunk, tasks), total=len(tasks), desc="scenes"):
            store.extend(chunk)
            records.extend(chunk)
    wanted = set(range(args.start, args.start + args.episodes))
    print(table([r for r in records if r["env_seed"] in wanted], args.splits))


if __name__ == "__main__":
    main()
