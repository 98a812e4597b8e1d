"""Every retrieval method at k = 1 and k = 5 through ``gym.make``, as the thesis' Table 7.2.

Runs the same episodes ``kdpe-gym bench`` would (one episode = the whole split, the support
drawn from the episode seed) and writes the records (``records.jsonl``, one JSON line per
episode, resumable: finished episodes are skipped) and the retrieval family's report
(:mod:`kdpe_gym.retrieval.report`) into ``--out``. It exists because ``kdpe-gym bench`` does
not yet run this env (its vector-env runner cannot unbatch Gymnasium ``Text`` spaces); with
the bench fixed, ``kdpe-gym bench --tasks PersonalizedRetrieval ...`` replaces it.

The support-based methods run ``--draws`` seeded support draws at k = 1 (mean ± std, the
thesis' protocol) and one at k = 5; the text baselines use no support image, so one episode
per column measures them (their mean does not depend on the draw).

    python benchmarks/retrieval_methods.py --embedder SPEC --root DATASET --out DIR
                                           [--draws 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import torch

TEXT_METHODS = ("text-coarse", "text-discriminative", "text-rich")
SUPPORT_METHODS = ("image", "image-text", "token")
ENV_ID = "kdpe_gym/PersonalizedRetrieval-v0"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--embedder", required=True)
    parser.add_argument("--root", required=True)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--draws", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    import gymnasium as gym

    import kdpe_gym  # noqa: F401 - registers the env ids
    from kdpe_gym.benchmark.methods import method_spec
    from kdpe_gym.contracts.agent import AgentContext
    from kdpe_gym.retrieval.methods.alpha_sweep import run_episode
    from kdpe_gym.retrieval.report import RECORD_INFO_KEYS, report_markdown, report_plots

    args.out.mkdir(parents=True, exist_ok=True)
    records_path = args.out / "records.jsonl"
    records = (
        [json.loads(line) for line in records_path.read_text().splitlines() if line.strip()]
        if records_path.exists()
        else []
    )
    done = {(r["method"], r["column"], r["env_seed"]) for r in records}
    plan = []
    for shots in (1, 5):
        seeds = range(args.draws) if shots == 1 else range(1)
        for method in (*TEXT_METHODS, *SUPPORT_METHODS):
            for seed in seeds if method in SUPPORT_METHODS else range(1):
                plan.append((shots, method, seed))
    envs = {}
    for shots, method, seed in plan:
        column = f"k = {shots}"
        if (method, column, seed) in done:
            continue
        if shots not in envs:
            envs[shots] = gym.make(ENV_ID, root=args.root, shots=shots)
        spec = method_spec(method)
        agent = spec.build(
            AgentContext(method=method, artifact=args.embedder, options={"device": args.device})
        )
        started = time.perf_counter()
        final = run_episode(envs[shots], agent, seed)
        record = {
            "method": method,
            "repeat": 0,
            "episode": seed,
            "env_seed": seed,
            "env_id": ENV_ID,
            "column": column,
            "error": None,
            "wall_s": round(time.perf_counter() - started, 2),
            **{key: final.get(key) for key in RECORD_INFO_KEYS},
            **agent.episode_stats(),
        }
        records.append(record)
        with records_path.open("a") as stream:
            stream.write(json.dumps(record) + "\n")
            stream.flush()
            os.fsync(stream.fileno())
        print(
            f"{method:20s} {column} seed {seed}: mAP {100 * final['mAP']:.2f} "
            f"({record['wall_s']:.0f} s)",
            flush=True,
        )
    report = report_markdown(records)
    tmp = args.out / "report.md.tmp"
    tmp.write_text(report)
    os.replace(tmp, args.out / "report.md")
    plots = report_plots(records, args.out)
    print(report)
    print("wrote", args.out / "report.md", *plots)


if __name__ == "__main__":
    main()
