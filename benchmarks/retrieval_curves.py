"""Embedder learning curves: validation mAP against training steps, from the checkpoints.

``kdpe-gym train-embedder --validate-on VAL`` stores its validation curve in the checkpoint
(``embedder.json``, ``training.validation``: at each validation the mAP of the
discriminative-text query, of the mean support image and of the context alone on another
seed's test split). This script prints the curves of one or more checkpoints as a table and
plots them on one figure (one colour per checkpoint, one line style per probe).

    python benchmarks/retrieval_curves.py --runs cpu-base=runs/retrieval/embedder \
        [--plot runs/retrieval/curves.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.embedders.checkpoints import read_description

PROBES = (("mAP_text", "discriminative text", "-"), ("mAP_image", "image", "--"),
          ("mAP_context", "context only", ":"))  # fmt: skip


def _curves(runs: list[tuple[str, Path]]) -> dict[str, list[dict]]:
    curves = {}
    for name, path in runs:
        training = read_description(path)["training"]
        points = training.get("validation") or []
        if not points:
            raise InputError(f"{path} has no validation curve: train it with --validate-on VAL")
        curves[name] = points
    return curves


def curve_markdown(curves: dict[str, list[dict]]) -> str:
    """One table per checkpoint: step, wall time and the three probes' mAP in %."""
    lines = []
    for name, points in curves.items():
        lines += [f"### {name}", "", "| step | wall (min) | text | image | context | score |"]
        lines.append("|---:|---:|---:|---:|---:|---:|")
        best = max(points, key=lambda p: p["score"])["step"]
        for p in points:
            mark = " (best)" if p["step"] == best else ""
            lines.append(
                f"| {p['step']}{mark} | {p['wall_s'] / 60:.1f} | {100 * p['mAP_text']:.2f} | "
                f"{100 * p['mAP_image']:.2f} | {100 * p['mAP_context']:.2f} | "
                f"{100 * p['score']:.2f} |"
            )
        lines.append("")
    return "\n".join(lines)


def plot_curves(curves: dict[str, list[dict]], path: Path) -> Path:
    """Validation mAP against steps for every checkpoint and probe."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6.4, 3.8))
    for index, (name, points) in enumerate(curves.items()):
        colour = f"C{index}"
        steps = [p["step"] for p in points]
        for key, label, style in PROBES:
            values = [100 * p[key] for p in points]
            axis.plot(steps, values, style, color=colour, marker="o", markersize=3,
                      label=f"{name}: {label}")  # fmt: skip
    axis.set_xlabel("training step")
    axis.set_ylabel("validation mAP (%)")
    axis.set_title("Embedder learning curves (another seed's test split)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=130)
    plt.close(figure)
    temporary.replace(path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", required=True, help="NAME=CHECKPOINT,... (train-embedder outs)")
    parser.add_argument("--plot", type=Path, help="PNG to write")
    args = parser.parse_args(argv)
    try:
        runs = []
        for item in args.runs.split(","):
            name, sep, path = item.partition("=")
            if not sep or not name or not path:
                raise InputError(f"--runs takes NAME=CHECKPOINT items, got {item!r}")
            runs.append((name, Path(path)))
        curves = _curves(runs)
    except InputError as exc:
        print(f"retrieval_curves: error: {exc}", file=sys.stderr)
        return 2
    print(curve_markdown(curves))
    if args.plot:
        print(f"wrote {plot_curves(curves, args.plot)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
