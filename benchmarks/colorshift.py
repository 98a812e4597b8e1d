"""Colour-shift robustness of image policies: the same policy on the standard scene and on its
colour-perturbed twin, every method on identical scenes and noise (prints a Markdown table).

Colour perturbation only changes what a camera sees, so the comparison needs image policies
(robot state + cameras, no object state). The script collects image demonstrations, trains an
image Diffusion Policy, and runs ``kdpe-gym bench`` twice (standard, ``--perturbed``) with the
same seeds; each stage resumes if interrupted. Defaults are sized for a CPU (slow: ResNet-18
encoders on two cameras); ``--paper`` uses the thesis protocol on a GPU.

    MUJOCO_GL=egl .venv/bin/python benchmarks/colorshift.py --out runs/colorshift
    MUJOCO_GL=egl .venv/bin/python benchmarks/colorshift.py --paper --device cuda --out runs/cs
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("runs/colorshift"))
    parser.add_argument("--task", default="Lift")
    parser.add_argument("--profile", default="ph", choices=["ph", "mh"])
    parser.add_argument("--demos", type=int, default=30)
    parser.add_argument("--train-steps", type=int, default=400)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--population", type=int, default=8)
    parser.add_argument("--max-steps", type=int, default=150)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--paper",
        action="store_true",
        help="thesis sizes: 200 demos, the paper training preset, the paper bench preset",
    )
    args = parser.parse_args()

    from kdpe_gym.benchmark.commands import run_bench
    from kdpe_gym.benchmark.config import PRESETS, BenchConfig, CheckpointSpec
    from kdpe_gym.manipulation.datasets.collect import CollectionConfig, collect
    from kdpe_gym.manipulation.datasets.lerobot_io import is_complete
    from kdpe_gym.manipulation.report import bar_plot, markdown_table
    from kdpe_gym.manipulation.training.presets import get_preset
    from kdpe_gym.manipulation.training.trainer import RUN_FILE, train

    out: Path = args.out
    data, ckpt = out / "data", out / "checkpoint"
    demos = 200 if args.paper else args.demos
    if not (data.exists() and is_complete(data)):
        config = CollectionConfig(task=args.task, profile=args.profile, episodes=demos, images=True)
        collect(config, data, resume=data.exists())

    if args.paper:
        preset = get_preset("paper")
    else:
        preset = get_preset("cpu-small").with_overrides(
            steps=args.train_steps, batch_size=args.batch_size
        )
    run_file = ckpt / RUN_FILE
    if not (run_file.exists() and json.loads(run_file.read_text())["step"] >= preset.steps):
        resume = run_file.exists()
        train(data, ckpt, preset, observations="image", resume=resume, device=args.device)

    sizes = dict(PRESETS["paper" if args.paper else "quick"])
    if not args.paper:
        sizes.update(
            episodes=args.episodes, repeats=args.repeats, population=args.population, threads=1
        )
    records = []
    for variant, perturbed in (("standard", False), ("colorshift", True)):
        run_dir = out / f"bench_{variant}"
        config = BenchConfig(
            tasks=(args.task,),
            checkpoints=(CheckpointSpec(args.task, args.profile, str(ckpt)),),
            perturbed=perturbed,
            max_steps=None if args.paper else args.max_steps,
            **{**sizes, "obs_mode": "image", "device": args.device},
        )
        run_bench(
            config,
            run_dir,
            resume=(run_dir / "run.json").exists(),
            processes=1 if args.paper else args.processes,
        )
        lines = (run_dir / "records.jsonl").read_text().splitlines()
        records += [json.loads(line) for line in lines if line.strip()]
    table = markdown_table(records)
    (out / "colorshift.md").write_text(table + "\n")
    bar_plot(records, out / "colorshift.png")
    print(table)
    print(f"\nreports: {out}/bench_standard/report.md, {out}/bench_colorshift/report.md")


if __name__ == "__main__":
    main()
