"""Pictures of one completion: the partial view, the completion coloured by its confidence, the
ground truth, and the chosen grasp on each (the report's per-episode figure).

:func:`completion_figure` draws given clouds; :func:`episode_figures` runs the grasp env and a
completion agent on a few seeds and draws each episode (``kdpe-gym completion-figures``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from kdpe_gym.geometry import rotation_6d_to_matrix


def _grasp_segments(action: np.ndarray, finger_length: float = 0.045) -> list[np.ndarray]:
    """Line segments (2, 3) of a 10-D grasp: the two fingers and the approach stem."""
    centre, rotation, width = (
        action[:3],
        rotation_6d_to_matrix(np.asarray(action[3:9])),
        float(action[9]),
    )
    approach, closing = rotation[:, 0], rotation[:, 1]
    left, right = centre + closing * width / 2, centre - closing * width / 2
    back = -approach * finger_length / 2
    tip = approach * finger_length / 2
    palm_left, palm_right = left + back, right + back
    stem = (palm_left + palm_right) / 2
    return [
        np.stack([palm_left, left + tip]),
        np.stack([palm_right, right + tip]),
        np.stack([palm_left, palm_right]),
        np.stack([stem, stem - approach * 0.06]),
    ]


def completion_figure(
    partial: np.ndarray,
    completed: np.ndarray,
    confidence: np.ndarray,
    truth: np.ndarray,
    path: str | Path,
    grasp: np.ndarray | None = None,
    title: str = "",
    max_points: int = 4000,
) -> Path:
    """Save a three-panel PNG (partial / completed by confidence / ground truth) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def thin(points: np.ndarray, *extra: np.ndarray):
        step = max(1, len(points) // max_points)
        return (points[::step], *(e[::step] for e in extra))

    fig = plt.figure(figsize=(12, 4.2))
    everything = np.concatenate([c for c in (partial, completed, truth) if len(c)])
    low, high = everything.min(0), everything.max(0)
    centre, half = (low + high) / 2, float((high - low).max()) / 2 + 0.01
    panels = [
        ("partial view", partial, None),
        ("completion (confidence)", completed, confidence),
        ("ground truth", truth, None),
    ]
    for k, (name, points, colour) in enumerate(panels):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        if len(points):
            if colour is None:
                (shown,) = thin(points)
                ax.scatter(*shown.T, s=1, c="0.4")
            else:
                shown, values = thin(points, colour)
                art = ax.scatter(
                    *shown.T, s=1, c=values, cmap="viridis", vmin=float(values.min()), vmax=1.0
                )
                fig.colorbar(art, ax=ax, shrink=0.6, label="g(p)")
        if grasp is not None:
            for segment in _grasp_segments(grasp):
                ax.plot(*segment.T, color="red", linewidth=2)
        for set_limits, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
            set_limits(c - half, c + half)
        ax.set_title(name, fontsize=9)
        ax.set_box_aspect((1, 1, 1))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def episode_figures(
    checkpoint: str | Path,
    seeds: Sequence[int],
    out_dir: str | Path,
    split: str = "holdout_models",
    confidence: bool = True,
) -> list[Path]:
    """Run a completion agent (confidence-aware when ``confidence``) on the grasp env for each
    seed and draw each episode: partial, completion, ground truth, chosen grasp, outcome."""
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the env ids)
    from kdpe_gym.grasping.completion.agents import (
        CompletionGrasp,
        ConfidenceCompletionGrasp,
        observed_points,
    )
    from kdpe_gym.grasping.completion.completers import completer_from_checkpoint

    completer = completer_from_checkpoint(checkpoint)
    agent_class = ConfidenceCompletionGrasp if confidence else CompletionGrasp
    env = gym.make("kdpe_gym/GraspPartialView-v0", split=split)
    agent = agent_class(completer, env=env)
    written = []
    for seed in seeds:
        observation, info = env.reset(seed=int(seed))
        agent.reset(seed=int(seed), info=info)
        action = agent.act(observation)
        _, _, _, _, final = env.step(action)
        completion = agent.last_completion
        stats = agent.episode_stats()
        title = (
            f"{completer.method} · {split} · seed {seed} · {info['family']} · "
            f"outcome {final['outcome']}"
            + (f" · Jaccard {stats['jaccard']:.3f}" if "jaccard" in stats else "")
        )
        written.append(
            completion_figure(
                observed_points(observation),
                completion.points if completion is not None else np.zeros((0, 3)),
                completion.confidence if completion is not None else np.zeros(0),
                env.unwrapped.ground_truth_points(16384),
                Path(out_dir) / f"completion_{split}_{seed}.png",
                grasp=action,
                title=title,
            )
        )
    env.close()
    return written
