"""The concept/context bias probe (thesis Fig. 7.5): retrieval quality against α.

``q = norm((1 − α)·mean concept image embedding + α·text embedding of the query without *)``,
swept over α ∈ {0, 0.1, …, 1}, one env episode per α with the same seed (so the same support
draw and query order). α = 0 retrieves by the concepts' looks alone, α = 1 by the context words
alone. On ConCon-Chi mAP falls 74 % from its peak at α = 1 (thesis Fig. 7.5): a benchmark free of
context bias cannot be solved from the context alone. :func:`context_only_drop` is that number.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.methods.agents import ImageTextMethod
from kdpe_gym.retrieval.methods.resources import shared_embedder

ENV_ID = "kdpe_gym/PersonalizedRetrieval-v0"
DEFAULT_ALPHAS: tuple[float, ...] = tuple(round(0.1 * i, 1) for i in range(11))
SWEEP_METRICS: tuple[str, ...] = ("mAP", "mRR", "R@1", "R@5", "R@10", "mAP@5", "mAP@10")


def run_episode(env: Any, agent: Any, seed: int) -> dict[str, Any]:
    """One full episode of ``agent`` in ``env`` from ``reset(seed)``; the final ``info``."""
    observation, info = env.reset(seed=seed)
    agent.reset(seed=seed, info=info)
    while True:
        observation, _, terminated, truncated, info = env.step(agent.act(observation))
        if terminated or truncated:
            return dict(info)


def alpha_sweep(
    embedder_spec: str,
    env_kwargs: Mapping[str, Any] | None = None,
    alphas: Sequence[float] = DEFAULT_ALPHAS,
    seed: int = 0,
    device: str = "cpu",
    progress: bool = False,
    env: Any = None,
) -> list[dict[str, float]]:
    """mAP, mRR and R@k of the image-text mix for each α.

    Args:
        embedder_spec: a checkpoint folder or ``open_clip:MODEL:PATH``.
        env_kwargs: ``gym.make`` arguments of the retrieval env (``root``, ``split``,
            ``shots``); ignored when ``env`` is given.
        alphas: the mixing weights, each in [0, 1].
        seed: the episodes' seed (same support draw for every α).
        device: the embedder's device.
        progress: show bars (pool embedding, α loop).
        env: an already made env (tests); made from ``env_kwargs`` otherwise.

    Returns:
        One row per α: ``{"alpha": α, "mAP": ..., ...}`` (metrics in [0, 1]).
    """
    import gymnasium as gym
    from tqdm.auto import tqdm

    import kdpe_gym  # noqa: F401 - registers the env ids

    if not alphas or any(not 0.0 <= a <= 1.0 for a in alphas):
        raise InputError(f"alphas must be a non-empty list of values in [0, 1], got {alphas}")
    own_env = env is None
    if own_env:
        env = gym.make(ENV_ID, **dict(env_kwargs or {}))
    agent = ImageTextMethod(
        shared_embedder(embedder_spec, device),
        embedder_key=embedder_spec,
        device=device,
        progress=progress,
    )
    rows = []
    try:
        for alpha in tqdm(alphas, desc="alpha sweep", disable=not progress):
            agent.alpha = float(alpha)
            final = run_episode(env, agent, seed)
            rows.append({"alpha": float(alpha)} | {k: float(final[k]) for k in SWEEP_METRICS})
    finally:
        if own_env:
            env.close()
    return rows


def context_only_drop(rows: Sequence[Mapping[str, float]], metric: str = "mAP") -> float:
    """Relative drop of ``metric`` from its peak over α to its value at α = 1 (0 = no drop)."""
    at_one = [row[metric] for row in rows if row["alpha"] == 1.0]
    if not at_one:
        raise InputError("the sweep has no alpha = 1 row")
    peak = max(row[metric] for row in rows)
    return 0.0 if peak <= 0 else float((peak - at_one[0]) / peak)


def sweep_markdown(sweeps: Mapping[str, Sequence[Mapping[str, float]]]) -> str:
    """A table of mAP (%) against α, one column per dataset, and each one's drop at α = 1."""
    names = list(sweeps)
    alphas = sorted({row["alpha"] for rows in sweeps.values() for row in rows})
    lines = ["| α | " + " | ".join(f"{name} mAP" for name in names) + " |"]
    lines.append("|---:|" + "---:|" * len(names))
    for alpha in alphas:
        cells = []
        for name in names:
            value = [row["mAP"] for row in sweeps[name] if row["alpha"] == alpha]
            cells.append(f"{100 * value[0]:.2f}" if value else "—")
        lines.append(f"| {alpha:.1f} | " + " | ".join(cells) + " |")
    drops = ", ".join(
        f"{name}: {100 * context_only_drop(rows):.1f} %" for name, rows in sweeps.items()
    )
    lines += ["", f"Drop of mAP from its peak to α = 1 (context only): {drops}."]
    return "\n".join(lines) + "\n"


def plot_alpha_sweep(
    sweeps: Mapping[str, Sequence[Mapping[str, float]]], path: Path, metric: str = "mAP"
) -> Path:
    """Plot ``metric`` (%) against α, one line per dataset (matplotlib, Agg); returns ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(5.5, 3.6))
    for name, rows in sweeps.items():
        ordered = sorted(rows, key=lambda row: row["alpha"])
        axes.plot(
            [row["alpha"] for row in ordered],
            [100 * row[metric] for row in ordered],
            marker="o",
            label=f"{name} (drop at α=1: {100 * context_only_drop(ordered, metric):.0f} %)",
        )
    axes.set_xlabel("α (0: concept images only, 1: context text only)")
    axes.set_ylabel(f"{metric} (%)")
    axes.set_title("Concept/context bias probe")
    axes.set_xticks(np.linspace(0, 1, 11))
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    figure.savefig(tmp, dpi=120)
    plt.close(figure)
    os.replace(tmp, path)
    return path


def write_sweep(sweeps: Mapping[str, Sequence[Mapping[str, float]]], out_dir: Path) -> list[Path]:
    """``alpha_sweep.json``, ``alpha_sweep.md`` and ``alpha_sweep.png`` in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in (
        ("alpha_sweep.json", json.dumps({k: list(v) for k, v in sweeps.items()}, indent=1)),
        ("alpha_sweep.md", sweep_markdown(sweeps)),
    ):
        path = out_dir / name
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        written.append(path)
    written.append(plot_alpha_sweep(sweeps, out_dir / "alpha_sweep.png"))
    return written
