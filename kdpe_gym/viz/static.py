"""Static pictures of what the viewer shows, for papers and READMEs (matplotlib, Agg).

:func:`decision_png` draws one decision as the rerun recording shows it: the scene cloud, the
end-effector path so far, every trajectory of the population coloured by its score on the same
colour scale (:class:`~kdpe_gym.viz.colors.ScoreScale`), the executed one in red — one panel per
bandwidth setting when the decision was re-scored under several. :func:`grasp_png` does the same
for a grasp: partial and completed clouds and the candidate grasps.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from kdpe_gym.errors import InputError
from kdpe_gym.viz.colors import CHOSEN_COLOR, ScoreScale
from kdpe_gym.viz.logging import HandGeometry, gripper_outline
from kdpe_gym.viz.population import PopulationView, trajectory_poses

if TYPE_CHECKING:
    from kdpe_gym.viz.dataset import DemoTrack

MAX_CLOUD_POINTS = 6000


@dataclass(frozen=True)
class Panel:
    """One 3D panel: a title, the population's scores (or ``None``) and which member to
    highlight."""

    title: str
    scores: np.ndarray | None
    highlight: int
    label: str = "score"


def _figure(n_panels: int, size: float = 5.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 2 if n_panels == 4 else min(n_panels, 3)
    rows = int(np.ceil(n_panels / cols))
    fig = plt.figure(figsize=(size * cols, size * rows * 0.85))
    axes = [fig.add_subplot(rows, cols, i + 1, projection="3d") for i in range(n_panels)]
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.94, wspace=0.12, hspace=0.12)
    return fig, axes


def _subsample(points: np.ndarray, colors: np.ndarray, limit: int, seed: int = 0):
    if points.shape[0] <= limit:
        return points, colors
    keep = np.random.default_rng(seed).choice(points.shape[0], size=limit, replace=False)
    keep.sort()
    return points[keep], colors[keep]


def _frame_box(ax, low: np.ndarray, high: np.ndarray) -> None:
    centre, half = (low + high) / 2, max(float(np.max(high - low)) / 2, 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def _colorbar(ax, scale: ScoreScale) -> None:
    """The colour bar of ``scale`` beside ``ax``, labelled with what the score is."""
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    mappable = ScalarMappable(Normalize(scale.low, scale.high), cmap=scale.cmap)
    plt.colorbar(mappable, ax=ax, shrink=0.6, pad=0.1, label=scale.label)


def _save(fig, path: str | Path) -> Path:
    """Write the figure atomically (tmp file, then rename) and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path


def decision_png(
    path: str | Path,
    view: PopulationView,
    panels: Sequence[Panel],
    cloud: tuple[np.ndarray, np.ndarray] | None = None,
    eef_path: np.ndarray | None = None,
    margin: float = 0.06,
    elevation: float = 20.0,
    azimuth: float = 35.0,
) -> Path:
    """Draw one decision, one panel per entry of ``panels``, and write a PNG to ``path``.

    Args:
        view: the decision's population.
        panels: what colours each panel (e.g. the executed method's score, then other
            bandwidths with their winners).
        cloud: the scene as (M, 3) points and (M, 3) uint8 colours, cropped to the population's
            neighbourhood.
        eef_path: (K, 3) end-effector positions up to the decision.
        margin: metres of scene shown around the executed slices and the end effector.
        elevation: the camera elevation of the 3D panels (degrees, matplotlib's convention).
        azimuth: the camera azimuth of the 3D panels (degrees, matplotlib's convention).
    """
    if not panels:
        raise InputError("a decision picture needs at least one panel")
    poses = trajectory_poses(view.actions, view.layout)[0]
    executed = range(*view.executed.indices(np.asarray(view.actions).shape[1]))
    run = poses.positions[:, executed[0] : executed[-1] + 1]
    extent = [run.reshape(-1, 3)]
    if eef_path is not None and len(eef_path):
        extent.append(np.asarray(eef_path)[-1:])
    stacked = np.concatenate(extent)
    centre = (stacked.min(axis=0) + stacked.max(axis=0)) / 2
    half = float(np.max(stacked.max(axis=0) - stacked.min(axis=0))) / 2 + margin
    low, high = centre - half, centre + half
    fig, axes = _figure(len(panels))
    scene = None
    if cloud is not None and len(cloud[0]):
        points, colors = cloud
        inside = np.all((points >= low) & (points <= high), axis=1)
        scene = _subsample(points[inside], colors[inside], MAX_CLOUD_POINTS)
    for ax, panel in zip(axes, panels, strict=True):
        if scene is not None:
            ax.scatter(*scene[0].T, c=scene[1] / 255.0, s=1.5, alpha=0.3, depthshade=False)
        if eef_path is not None and len(eef_path):
            e = np.asarray(eef_path)
            ax.plot(*e.T, color="orange", lw=1.5, label="end effector so far")
        scale = None
        if panel.scores is not None:
            scale = ScoreScale.fit(panel.scores, panel.label)
            colors = scale.rgba_float(panel.scores)
            order = np.argsort(panel.scores)  # low scores first, so the dense ones stay on top
        else:
            colors = np.tile([0.6, 0.6, 0.6, 1.0], (len(view), 1))
            order = np.arange(len(view))
        for i in order:
            ax.plot(*run[i].T, color=colors[i], lw=1.2)
            # matplotlib does not clip 3D lines to the axes box: cut the unexecuted tail there
            tail = poses.positions[i, executed[-1] :].copy()
            tail[~np.all((tail >= low) & (tail <= high), axis=1)] = np.nan
            ax.plot(*tail.T, color=colors[i], lw=0.5, alpha=0.4)
        closed = poses.gripper[:, executed[0] : executed[-1] + 1] > 0
        ax.scatter(*run[closed].T, color="black", s=2, depthshade=False, label="gripper closed")
        ax.plot(
            *run[panel.highlight].T, color=CHOSEN_COLOR[:3] / 255, lw=3.0, label="chosen", zorder=10
        )
        _frame_box(ax, low, high)
        ax.view_init(elev=elevation, azim=azimuth)
        ax.set_title(panel.title, fontsize=9)
        if scale is not None:
            _colorbar(ax, scale)
    axes[0].legend(loc="upper left", fontsize=7)
    return _save(fig, path)


def grasp_png(
    path: str | Path,
    partial: np.ndarray | None = None,
    completed: np.ndarray | None = None,
    confidence: np.ndarray | None = None,
    ground_truth: np.ndarray | None = None,
    grasp_positions: np.ndarray | None = None,
    grasp_rotations: np.ndarray | None = None,
    grasp_widths: np.ndarray | float | None = None,
    grasp_scores: np.ndarray | None = None,
    chosen: int | None = None,
    hand: HandGeometry | None = None,
    max_drawn: int = 12,
    elevation: float = 25.0,
    azimuth: float = -60.0,
) -> Path:
    """A grasp picture: the partial view (black), the completed cloud coloured by confidence,
    the ground truth (light grey), the ``max_drawn`` best candidate grasps coloured by score
    and the chosen one in red, seen from ``elevation``/``azimuth`` (degrees). Every argument
    but ``path`` is optional; ``hand`` defaults to :class:`HandGeometry`."""
    hand = hand or HandGeometry()
    fig, (ax,) = _figure(1, size=6.0)
    clouds = [c for c in (partial, completed, ground_truth) if c is not None and len(c)]
    if not clouds:
        raise InputError("a grasp picture needs at least one of partial, completed, ground_truth")
    stacked = np.concatenate(clouds)
    if ground_truth is not None and len(ground_truth):
        gt = _subsample(np.asarray(ground_truth), np.zeros(len(ground_truth)), MAX_CLOUD_POINTS)[0]
        ax.scatter(*gt.T, color="0.6", s=1, alpha=0.5, label="ground truth", depthshade=False)
    if completed is not None and len(completed):
        c = np.asarray(completed)
        conf = np.ones(len(c)) if confidence is None else np.asarray(confidence)
        c, conf = _subsample(c, conf, MAX_CLOUD_POINTS)
        scale = ScoreScale("completion confidence", 0.0, 1.0)
        ax.scatter(*c.T, c=scale.rgba_float(conf), s=2, label="completed", depthshade=False)
        _colorbar(ax, scale)
    if partial is not None and len(partial):
        p = _subsample(np.asarray(partial), np.zeros(len(partial)), MAX_CLOUD_POINTS)[0]
        ax.scatter(*p.T, color="black", s=1, label="partial view", depthshade=False)
    if grasp_positions is not None and grasp_rotations is not None:
        positions = np.asarray(grasp_positions).reshape(-1, 3)
        rotations = np.asarray(grasp_rotations).reshape(-1, 3, 3)
        widths = np.broadcast_to(
            np.asarray(hand.max_width if grasp_widths is None else grasp_widths, float),
            (len(positions),),
        )
        colors = np.tile([0.2, 0.4, 0.9, 1.0], (len(positions), 1))
        if grasp_scores is not None and len(positions):
            colors = ScoreScale.fit(np.asarray(grasp_scores), "grasp score", "plasma").rgba_float(
                np.asarray(grasp_scores)
            )
        ranked = (
            np.argsort(-np.asarray(grasp_scores))
            if grasp_scores is not None
            else np.arange(len(positions))
        )
        drawn = [int(i) for i in ranked[:max_drawn]]
        if chosen is not None and chosen not in drawn:
            drawn.append(chosen)
        for i in drawn:
            chosen_one = chosen is not None and i == chosen
            for strip in gripper_outline(positions[i], rotations[i], widths[i], hand):
                ax.plot(
                    *strip.T,
                    color=CHOSEN_COLOR[:3] / 255 if chosen_one else colors[i],
                    lw=2.5 if chosen_one else 0.8,
                )
        if len(positions):
            stacked = np.concatenate([stacked, positions])
    low, high = stacked.min(axis=0) - 0.03, stacked.max(axis=0) + 0.03
    _frame_box(ax, low, high)
    ax.view_init(elev=elevation, azim=azimuth)
    ax.legend(loc="upper left", fontsize=7)
    return _save(fig, path)


def demos_png(
    path: str | Path,
    tracks: Sequence[DemoTrack],
    cloud: tuple[np.ndarray, np.ndarray] | None = None,
    margin: float = 0.05,
    elevation: float = 20.0,
    azimuth: float = 35.0,
) -> Path:
    """Demonstrations overlaid: each end-effector path coloured by its skill tier (the
    recording's colours), black dots where the gripper was commanded closed, the scene cloud."""
    from kdpe_gym.viz.dataset import TIER_COLORS

    if not tracks:
        raise InputError("no demonstrations to draw")
    fig, (ax,) = _figure(1, size=6.5)
    stacked = np.concatenate([t.eef for t in tracks])
    centre = (stacked.min(axis=0) + stacked.max(axis=0)) / 2
    half = float(np.max(stacked.max(axis=0) - stacked.min(axis=0))) / 2 + margin
    low, high = centre - half, centre + half
    if cloud is not None and len(cloud[0]):
        points, colors = cloud
        inside = np.all((points >= low) & (points <= high), axis=1)
        points, colors = _subsample(points[inside], colors[inside], MAX_CLOUD_POINTS)
        ax.scatter(*points.T, c=colors / 255.0, s=1.5, alpha=0.3, depthshade=False)
    for track in tracks:
        color = np.array(TIER_COLORS.get(track.skill_tier, (150, 150, 150))) / 255
        label = f"{track.dataset} #{track.episode_index} {track.operator} ({track.skill_tier})"
        ax.plot(*track.eef.T, color=color, lw=1.8, label=label)
        closed = track.target[track.grip > 0]
        ax.scatter(*closed.T, color="black", s=2, depthshade=False)
    _frame_box(ax, low, high)
    ax.view_init(elev=elevation, azim=azimuth)
    ax.legend(loc="upper left", fontsize=7)
    return _save(fig, path)
