"""Log kdpe-gym data to a rerun recording: populations, decisions, point clouds, grasps.

Every function takes the :class:`rerun.RecordingStream` to write to (never rerun's global one,
so several recordings can be built side by side) and an entity path, and logs at the stream's
current time (set it with ``rec.set_time("env_step", sequence=k)``). Use them in your own loop::

    import rerun as rr
    from kdpe_gym import viz
    rec = rr.RecordingStream("my_analysis")
    rec.save("decisions.rrd")
    for record in policy.records:
        rec.set_time("env_step", sequence=record.env_step)
        viz.log_decision_record(rec, "world/decision", record)

Entity layout of :func:`log_population` under ``path``: ``trajectories`` (the executed slice of
all N members, one line strip each, coloured by score), ``unexecuted`` (the rest of the
horizon, thin), ``waypoints`` (a point per executed action, coloured and sized by the gripper
command), ``frames`` (orientation axes at a few waypoints), ``chosen`` (the executed member,
thick, red) and ``scores`` (a bar chart of the N scores).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from kdpe_gym.errors import InputError
from kdpe_gym.selection import ActionLayout
from kdpe_gym.viz.colors import (
    AXIS_COLORS,
    CHOSEN_COLOR,
    GRIPPER_CLOSED_COLOR,
    GRIPPER_OPEN_COLOR,
    ScoreScale,
    gripper_colors,
    score_colors,
)
from kdpe_gym.viz.population import PopulationView, trajectory_poses

if TYPE_CHECKING:
    from kdpe_gym.manipulation.wrappers.policies import DecisionRecord

LINE_RADIUS = 0.0015
CHOSEN_RADIUS = 0.004
FRAME_LENGTH = 0.025


def log_world_frame(rec: rr.RecordingStream, path: str = "world") -> None:
    """Declare ``path`` z-up and right-handed (robosuite's and MuJoCo's world), so the viewer
    shows the scene upright."""
    rec.log(path, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)


def log_population(
    rec: rr.RecordingStream,
    path: str,
    view: PopulationView,
    scores: np.ndarray | None = None,
    scale: ScoreScale | None = None,
    frame_waypoints: int = 3,
) -> ScoreScale | None:
    """Draw every trajectory of a decision, coloured by ``scores``, the chosen one highlighted.

    Args:
        rec: the recording to write to.
        path: entity path of the population (e.g. ``"world/population"``).
        view: the decision's population.
        scores: (N,) one score per member (higher = warmer colour), or ``None`` for grey.
        scale: the colour scale; by default fitted to ``scores`` of this decision.
        frame_waypoints: how many executed waypoints per trajectory get orientation axes
            (spread evenly from the first to the last executed action; 0 for none).

    Returns:
        The scale used (``None`` without scores), so legends and other layers can match it.
    """
    n = len(view)
    if scores is not None:
        scores = np.asarray(scores, dtype=np.float64).reshape(-1)
        if scores.shape[0] != n:
            raise InputError(f"got {scores.shape[0]} scores for a population of {n}")
        scale = scale or ScoreScale.fit(scores, "score")
    else:
        scale = None
    colors = score_colors(scores if scores is not None else np.zeros(n), scale)
    labels = [
        f"#{i}" + ("" if scores is None else f" {scale.label}={scores[i]:.4g}") for i in range(n)
    ]
    full = trajectory_poses(view.actions, view.layout)
    executed = range(*view.executed.indices(np.asarray(view.actions).shape[1]))
    first, last = executed[0], executed[-1]
    for arm, poses in enumerate(full):
        prefix = path if len(full) == 1 else f"{path}/arm{arm}"
        run = poses.positions[:, first : last + 1]
        rec.log(
            f"{prefix}/trajectories",
            rr.LineStrips3D(
                list(run), colors=colors, radii=LINE_RADIUS, labels=labels, show_labels=False
            ),
        )
        rest = poses.positions[:, last:]
        rec.log(
            f"{prefix}/unexecuted",
            rr.LineStrips3D(list(rest), colors=colors[:, :3], radii=LINE_RADIUS / 2),
        )
        grip = poses.gripper[:, first : last + 1]
        rec.log(
            f"{prefix}/waypoints",
            rr.Points3D(
                run.reshape(-1, 3),
                colors=gripper_colors(grip.reshape(-1)),
                radii=np.where(grip.reshape(-1) > 0, 2.2, 1.4) * LINE_RADIUS,
            ),
        )
        if frame_waypoints > 0:
            steps = np.unique(np.linspace(first, last, frame_waypoints).round().astype(int))
            origins = poses.positions[:, steps].reshape(-1, 3)
            rotations = poses.rotations[:, steps].reshape(-1, 3, 3)
            rec.log(f"{prefix}/frames", _axes_arrows(origins, rotations, FRAME_LENGTH))
        rec.log(
            f"{prefix}/chosen",
            rr.LineStrips3D(
                [run[view.index]],
                colors=CHOSEN_COLOR,
                radii=CHOSEN_RADIUS,
                labels=[f"chosen #{view.index} ({view.method})"],
            ),
        )
    if scores is not None:
        rec.log(f"{path}/scores", rr.BarChart(scores, color=CHOSEN_COLOR[:3]))
    return scale


def _axes_arrows(origins: np.ndarray, rotations: np.ndarray, length: float) -> rr.Arrows3D:
    """x/y/z axes of each rotation as red/green/blue arrows from its origin."""
    vectors = np.concatenate([rotations[:, :, k] * length for k in range(3)])
    colors = np.repeat(AXIS_COLORS, origins.shape[0], axis=0)
    return rr.Arrows3D(
        origins=np.tile(origins, (3, 1)), vectors=vectors, colors=colors, radii=length / 25
    )


def log_decision_record(
    rec: rr.RecordingStream,
    path: str,
    record: DecisionRecord,
    layout: ActionLayout | None = None,
    scale: ScoreScale | None = None,
) -> None:
    """Log a :class:`~kdpe_gym.manipulation.wrappers.policies.DecisionRecord` as the record keeps
    it.

    A record holds the last executed action of every member (the KDE's support) and the
    chosen member's executed actions, not the whole population: this draws the N last actions
    as points coloured by the selector's own scores, the chosen actions as a red line strip,
    and the record's summary scalars under ``{path}/summary/…``. For all N trajectories use
    :func:`log_population` with the population (:mod:`kdpe_gym.viz.rollout` captures it).
    """
    scores = np.asarray(record.scores, dtype=np.float64)
    scale = scale or ScoreScale.fit(_log_if_positive(scores), f"{record.method} score")
    last = np.asarray(record.last_actions)
    layout = layout or ActionLayout()
    poses = trajectory_poses(last[:, None], layout)[0]
    chosen = trajectory_poses(np.asarray(record.chosen)[None], layout)[0]
    rec.log(
        f"{path}/last_actions",
        rr.Points3D(
            poses.positions[:, 0],
            colors=score_colors(_log_if_positive(scores), scale),
            radii=2.5 * LINE_RADIUS,
            labels=[f"#{i} score={s:.4g}" for i, s in enumerate(scores)],
            show_labels=False,
        ),
    )
    rec.log(
        f"{path}/chosen",
        rr.LineStrips3D(
            [chosen.positions[0]],
            colors=CHOSEN_COLOR,
            radii=CHOSEN_RADIUS,
            labels=[f"chosen #{record.index} ({record.method})"],
        ),
    )
    for key, value in record.summary().items():
        if isinstance(value, int | float) and key not in ("env_index", "episode_seed"):
            rec.log(f"{path}/summary/{key}", rr.Scalars(float(value)))


def _log_if_positive(scores: np.ndarray) -> np.ndarray:
    """Densities colour best on a log scale; scores that may be negative (log densities) as is."""
    return np.log(scores) if np.all(scores > 0) else scores


def log_point_cloud(
    rec: rr.RecordingStream,
    path: str,
    points: np.ndarray,
    colors: np.ndarray | None = None,
    confidence: np.ndarray | None = None,
    scale: ScoreScale | None = None,
    radius: float = 0.002,
    static: bool = False,
) -> ScoreScale | None:
    """A point cloud, with its own colours or coloured by a per-point confidence in [0, 1].

    ``confidence`` (e.g. a shape-completion network's g(p)) wins over ``colors``; its default
    scale is [0, 1] on ``viridis``. Returns the scale used for confidence, else ``None``.
    """
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"a point cloud must have shape (M, 3), got {points.shape}")
    if confidence is not None:
        confidence = np.asarray(confidence, dtype=np.float64).reshape(-1)
        if confidence.shape[0] != points.shape[0]:
            raise InputError(f"got {confidence.shape[0]} confidences for {points.shape[0]} points")
        scale = scale or ScoreScale("confidence", 0.0, 1.0)
        colors = scale.rgba_bytes(confidence)
    else:
        scale = None
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape[0] != points.shape[0]:
            raise InputError(f"got {colors.shape[0]} colours for {points.shape[0]} points")
    rec.log(path, rr.Points3D(points, colors=colors, radii=radius), static=static)
    return scale


@dataclass(frozen=True)
class HandGeometry:
    """A parallel-jaw hand as drawn (metres); defaults are GPD's hand and a 2F-85 aperture.

    Attributes:
        depth: finger length along the approach axis.
        height: hand thickness along the finger-plane normal (drawn as the stem length).
        max_width: the largest opening, used when a grasp gives no width.
        tip_offset: how far the fingertips lie in front of the grasp centre along the
            approach axis (0: the centre is between the fingertips).
    """

    depth: float = 0.06
    height: float = 0.02
    max_width: float = 0.085
    tip_offset: float = 0.0


def gripper_outline(
    position: np.ndarray,
    rotation: np.ndarray,
    width: float,
    hand: HandGeometry | None = None,
) -> list[np.ndarray]:
    """Two line strips of a parallel-jaw gripper: the fingers joined by the palm, and the stem
    behind it.

    Frame convention: ``position`` is the grasp centre (``hand.tip_offset`` behind the
    fingertips' mid-point), ``rotation``'s columns are the approach direction (towards the
    object), the closing direction (finger to finger) and their cross product (GPD's hand
    frame). ``hand`` defaults to :class:`HandGeometry`.
    """
    hand = hand or HandGeometry()
    p = np.asarray(position, dtype=np.float64).reshape(3)
    r = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    approach, closing = r[:, 0], r[:, 1]
    half = 0.5 * float(width)
    front = p + hand.tip_offset * approach
    tip_a, tip_b = front + half * closing, front - half * closing
    base_a, base_b = tip_a - hand.depth * approach, tip_b - hand.depth * approach
    palm = 0.5 * (base_a + base_b)
    return [
        np.stack([tip_a, base_a, base_b, tip_b]),
        np.stack([palm, palm - hand.height * 2 * approach]),
    ]


def log_grasps(
    rec: rr.RecordingStream,
    path: str,
    positions: np.ndarray,
    rotations: np.ndarray,
    widths: np.ndarray | float | None = None,
    scores: np.ndarray | None = None,
    chosen: int | None = None,
    hand: HandGeometry | None = None,
    labels: Sequence[str] | None = None,
    static: bool = False,
) -> ScoreScale | None:
    """Candidate grasps as gripper outlines, coloured by ``scores``, the chosen one in red.

    Args:
        positions: (G, 3) grasp centres; rotations: (G, 3, 3) hand frames (see
            :func:`gripper_outline`); widths: (G,) openings (default ``hand.max_width``).
        scores: (G,) e.g. the planner's antipodal score; higher is warmer.
        chosen: index of the executed grasp, drawn again at ``{path}/chosen``.
        static: log for every time of every timeline (a grasp scene that does not change).
    """
    hand = hand or HandGeometry()
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    g = positions.shape[0]
    if rotations.shape[0] != g:
        raise InputError(f"got {rotations.shape[0]} rotations for {g} grasp positions")
    widths_arr = np.broadcast_to(
        np.asarray(hand.max_width if widths is None else widths, dtype=np.float64), (g,)
    )
    scale = None if scores is None or g == 0 else ScoreScale.fit(np.asarray(scores), "score")
    colors = score_colors(np.zeros(g) if scores is None else np.asarray(scores), scale)
    strips, strip_colors, strip_labels = [], [], []
    for i in range(g):
        outline = gripper_outline(positions[i], rotations[i], widths_arr[i], hand)
        strips += outline
        strip_colors += [colors[i]] * len(outline)
        text = labels[i] if labels is not None else f"grasp #{i}"
        if scores is not None:
            text += f" score={float(np.asarray(scores)[i]):.3g}"
        strip_labels += [text] * len(outline)
    rec.log(
        f"{path}/candidates",
        rr.LineStrips3D(
            strips, colors=strip_colors, radii=0.001, labels=strip_labels, show_labels=False
        ),
        static=static,
    )
    if chosen is not None:
        if not 0 <= chosen < g:
            raise InputError(f"chosen grasp {chosen} is outside {g} candidates")
        outline = gripper_outline(positions[chosen], rotations[chosen], widths_arr[chosen], hand)
        rec.log(
            f"{path}/chosen",
            rr.LineStrips3D(outline, colors=CHOSEN_COLOR, radii=0.003, labels=["chosen grasp"]),
            static=static,
        )
    return scale


def log_eef(
    rec: rr.RecordingStream,
    path: str,
    history: np.ndarray,
    rotation: np.ndarray,
    gripper: float,
) -> None:
    """The end-effector path so far (``{path}/path``) and its current pose with axes and a
    gripper-coloured marker (``{path}/pose``)."""
    history = np.asarray(history, dtype=np.float64).reshape(-1, 3)
    rec.log(f"{path}/path", rr.LineStrips3D([history], colors=[[255, 170, 0]], radii=0.002))
    rec.log(
        f"{path}/pose",
        rr.Transform3D(translation=history[-1], mat3x3=np.asarray(rotation)),
        rr.TransformAxes3D(0.05),
    )
    color = GRIPPER_CLOSED_COLOR if gripper > 0 else GRIPPER_OPEN_COLOR
    rec.log(f"{path}/gripper", rr.Points3D(history[-1:], colors=color, radii=0.006))
