"""Score a trained completion model on a completion dataset: the thesis' Table 6.1 protocol.

For each sample of the chosen splits the model completes the partial cloud, in the
ground-truth normalised frame (``frame="gt"``, the thesis' protocol: training and scoring both
happen in the complete object's frame) or in the frame it estimates from the partial view
alone (``frame="estimated"``, what a grasping agent can do), and the completion is scored
against the ground truth in the ground-truth frame
(:func:`~kdpe_gym.grasping.completion.metrics.completion_metrics`). The ``partial`` baseline scores
the
observed cloud itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.errors import InputError
from kdpe_gym.grasping.completion.completers import Completer
from kdpe_gym.grasping.completion.data import CompletionDataset
from kdpe_gym.grasping.completion.metrics import completion_metrics
from kdpe_gym.grasping.completion.sources import SPLITS

FRAMES = ("gt", "estimated")


def evaluate_on_dataset(
    completer: Completer | None,
    data: str | Path,
    splits: tuple[str, ...] = SPLITS,
    limit: int | None = None,
    frame: str = "gt",
    seed: int = 0,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """One record per scored sample: split, family, model, view, metrics, completion seconds.

    ``completer=None`` scores the partial cloud itself (the no-completion baseline); ``limit``
    caps the samples per split (the first ones, in the dataset's order).
    """
    from tqdm import tqdm

    if frame not in FRAMES:
        raise InputError(f"unknown frame {frame!r}; choose one of {FRAMES}")
    records = []
    for split in splits:
        dataset = CompletionDataset(data, splits=(split,))
        count = len(dataset) if limit is None else min(limit, len(dataset))
        label = completer.method if completer is not None else "partial"
        for index in tqdm(range(count), desc=f"eval {label} {split}", disable=not progress):
            item = dataset[index]
            truth_frame = dataset.frame(index)
            if completer is None:
                normalised, seconds, points = item["partial"], 0.0, len(item["partial"])
            else:
                partial_world = truth_frame.to_world(item["partial"])
                given = truth_frame if frame == "gt" else None
                completion = completer.complete(partial_world, seed=seed + index, frame=given)
                seconds, points = completion.timings["total"], len(completion.points)
                normalised = truth_frame.to_normalised(completion.points) if points else None
            metrics = (
                completion_metrics(normalised, item["complete"])
                if normalised is not None
                else {
                    "jaccard": 0.0,
                    "chamfer_l1": float("nan"),
                    "chamfer_l2": float("nan"),
                    "f_score": 0.0,
                }
            )
            records.append(
                {
                    "method": label,
                    "split": split,
                    "family": item["family"],
                    "model": int(item["model"]),
                    "view": int(item["view"]),
                    "completed_points": int(points),
                    "completion_seconds": float(seconds),
                    **metrics,
                }
            )
    return records


def summary_table(records: list[dict[str, Any]]) -> str:
    """Table 6.1 layout from dataset records: mean Jaccard per method and split (plus Chamfer
    L1 and F-score over all splits)."""
    methods = list(dict.fromkeys(r["method"] for r in records))
    splits = [s for s in SPLITS if any(r["split"] == s for r in records)]
    lines = [
        "| Method | " + " | ".join(splits) + " | Chamfer L1 | F-score@1% | s / completion |",
        "|---|" + "---:|" * (len(splits) + 3),
    ]
    for method in methods:
        mine = [r for r in records if r["method"] == method]
        cells = []
        for split in splits:
            values = [r["jaccard"] for r in mine if r["split"] == split]
            cells.append(f"{np.mean(values):.4f} (n={len(values)})" if values else "—")
        chamfer = [r["chamfer_l1"] for r in mine if np.isfinite(r["chamfer_l1"])]
        lines.append(
            f"| {method} | "
            + " | ".join(cells)
            + f" | {np.mean(chamfer) if chamfer else float('nan'):.4f}"
            + f" | {np.mean([r['f_score'] for r in mine]):.3f}"
            + f" | {np.median([r['completion_seconds'] for r in mine]):.3f} |"
        )
    return "\n".join(lines)
