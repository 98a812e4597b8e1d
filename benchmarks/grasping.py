"""Grasp success of OracleGrasp and PartialViewGrasp on ``kdpe_gym/GraspPartialView-v0``, and speed.

For every split, episodes with env seeds ``0 … E-1`` (the same seeds for both agents: paired),
each through ``gym.make`` after ``import kdpe_gym``: reset, the agent plans, one step executes
the grasp. Records are appended to ``OUT/records.jsonl`` as they finish (a rerun with the same
``--out`` skips the episodes already there), then the report prints, as Markdown:

1. success per split and per object family with 95 % Wilson intervals, and the outcome
   breakdown (:mod:`kdpe_gym.grasping.success`);
2. speed medians: reset (drop + settle + depth + cloud, the object's scene already compiled;
   and the first reset of a model, which also compiles its scene), one grasp execution
   (``step``, for grasps that reach the physics), and the planner on the 2048-point partial
   cloud and on the oracle's ground-truth cloud. Wall time and the worker's CPU time are both
   given: on a shared machine the CPU time is the cost of the work itself.

    MUJOCO_GL=egl python benchmarks/grasping.py [--episodes 200] [--workers 2]
        [--splits train holdout_views holdout_models] [--methods oracle partial]
        [--objects procedural] [--hand robotiq85|panda] [--out runs/grasping_bench]

``--hand`` picks the env's hand (``gym.make(..., hand=...)``; the agents plan for it). Records
carry it, so one ``--out`` can hold both hands; the report covers the ``--hand`` asked for.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


def _run_chunk(args: tuple[str, str, list[int], tuple[str, ...], str]) -> list[dict[str, Any]]:
    """One worker's episodes of one split: every method on every seed."""
    split, objects, seeds, methods, hand = args
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)
    from kdpe_gym.grasping import OracleGrasp, PartialViewGrasp

    env = gym.make("kdpe_gym/GraspPartialView-v0", split=split, objects=objects, hand=hand)
    agents = {"oracle": OracleGrasp(env), "partial": PartialViewGrasp()}
    seen_models: set[int] = set()
    out = []
    for seed in seeds:
        for method in methods:
            agent = agents[method]
            w0, c0 = time.perf_counter(), time.process_time()
            obs, info = env.reset(seed=seed)
            reset_wall, reset_cpu = time.perf_counter() - w0, time.process_time() - c0
            first = info["model_index"] not in seen_models
            seen_models.add(info["model_index"])
            agent.reset(seed=seed, info=info)
            p0 = time.process_time()
            action = agent.act(obs)
            plan_cpu = time.process_time() - p0
            w0, c0 = time.perf_counter(), time.process_time()
            _, _, _, _, final = env.step(action)
            step_wall, step_cpu = time.perf_counter() - w0, time.process_time() - c0
            record = {
                "method": method,
                "hand": hand,
                "split": split,
                "env_seed": seed,
                "success": bool(final["is_success"]),
                "outcome": final["outcome"],
                "family": final["family"],
                "model_name": final["model_name"],
                "model_index": final["model_index"],
                "view_index": final["view_index"],
                "num_visible": final["num_visible"],
                "lift_height": final["lift_height"],
                "hold_time": final["hold_time"],
                "reset_wall": reset_wall,
                "reset_cpu": reset_cpu,
                "first_reset_of_model": first,
                "plan_wall": agent.episode_stats()["plan_time"],
                "plan_cpu": plan_cpu,
                "step_wall": step_wall,
                "step_cpu": step_cpu,
                **{k: v for k, v in agent.episode_stats().items() if k != "plan_time"},
            }
            out.append(record)
    env.close()
    return out


def _median(values: list[float]) -> str:
    return f"{1000 * statistics.median(values):.0f}" if values else "–"


def speed_table(records: list[dict[str, Any]]) -> str:
    """Medians (ms) of reset, grasp execution and planning, wall and CPU."""
    cached = [r for r in records if not r["first_reset_of_model"]]
    first = [r for r in records if r["first_reset_of_model"]]
    physics = [r for r in records if r["outcome"] not in ("collision",)]
    partial = [r for r in records if r["method"] == "partial"]
    oracle = [r for r in records if r["method"] == "oracle"]
    rows = [
        ("reset, scene compiled (settle + depth + cloud)", cached, "reset", "≤ 100"),
        ("reset, first of a model (+ compile)", first, "reset", ""),
        ("grasp execution (step), physics reached", physics, "step", "≤ 1000"),
        ("grasp execution (step), all", records, "step", ""),
        ("planner, partial cloud (2048 points)", partial, "plan", "≤ 1000"),
        ("planner, oracle (8192 ground-truth points)", oracle, "plan", ""),
    ]
    lines = [
        "| operation | episodes | median wall (ms) | median CPU (ms) | target (ms) |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, rs, key, target in rows:
        lines.append(
            f"| {name} | {len(rs)} | {_median([r[key + '_wall'] for r in rs])} "
            f"| {_median([r[key + '_cpu'] for r in rs])} | {target} |"
        )
    return "\n".join(lines)


def main() -> None:
    from kdpe_gym.grasping.gripper import HANDS

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--splits", nargs="+", default=["train", "holdout_views", "holdout_models"])
    parser.add_argument("--methods", nargs="+", default=["oracle", "partial"])
    parser.add_argument("--objects", default="procedural")
    parser.add_argument("--hand", default="robotiq85", choices=sorted(HANDS))
    parser.add_argument("--out", type=Path, default=Path("runs/grasping_bench"))
    parser.add_argument("--chunk", type=int, default=10, help="episodes per worker task")
    args = parser.parse_args()

    from kdpe_gym.grasping.report import report_markdown, report_plots

    args.out.mkdir(parents=True, exist_ok=True)
    store = args.out / "records.jsonl"
    done: set[tuple[str, str, str, int]] = set()
    records: list[dict[str, Any]] = []
    if store.exists():
        for line in store.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                r.setdefault("hand", "robotiq85")  # records written before --hand existed
                records.append(r)
                done.add((r["hand"], r["method"], r["split"], r["env_seed"]))
    tasks = []
    for split in args.splits:
        todo = [
            s
            for s in range(args.episodes)
            if any((args.hand, m, split, s) not in done for m in args.methods)
        ]
        for i in range(0, len(todo), args.chunk):
            seeds = todo[i : i + args.chunk]
            tasks.append((split, args.objects, seeds, tuple(args.methods), args.hand))
    start = time.perf_counter()
    with store.open("a") as sink, ProcessPoolExecutor(max_workers=args.workers) as pool:
        for chunk in pool.map(_run_chunk, tasks):
            for r in chunk:
                if (r["hand"], r["method"], r["split"], r["env_seed"]) in done:
                    continue
                records.append(r)
                sink.write(json.dumps(r) + "\n")
            sink.flush()
            n = len(records)
            print(f"{n} records, {time.perf_counter() - start:.0f} s", flush=True)
    records = [
        r
        for r in records
        if r["split"] in args.splits and r["method"] in args.methods and r["hand"] == args.hand
    ]
    report = "\n\n".join(
        [
            f"## Grasp success ({args.objects} objects, {HANDS[args.hand].label}, "
            f"{args.episodes} seeded episodes per split and method)",
            report_markdown(records),
            "## Speed (medians)",
            speed_table(records),
        ]
    )
    report_plots(records, args.out)
    (args.out / "report.md").write_text(report + "\n")
    print(report)


if __name__ == "__main__":
    main()
