"""A grasp-from-partial-view episode, run and recorded: clouds, candidates, grasp, execution.

:func:`run_grasp_episode` plays one episode of ``kdpe_gym/GraspPartialView-v0``: the depth
camera's partial cloud, optionally its completion by a trained model (points with confidence,
:mod:`kdpe_gym.grasping.completion`), the planner's candidate grasps on the completed cloud (or on
the
partial one), the best of them executed by the env, which renders the execution.
:func:`log_grasp_episode` writes it with the generic logging API: ``world/object/partial``,
``world/object/completed`` (coloured by confidence), ``world/object/ground_truth``,
``world/grasps/candidates`` / ``chosen`` (gripper outlines, coloured by planner score),
``world/camera`` (pinhole and pose) and the execution frames on the ``execution`` timeline.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from kdpe_gym.errors import InputError
from kdpe_gym.viz.logging import HandGeometry, log_grasps, log_point_cloud, log_world_frame

GRASP_ENV_ID = "kdpe_gym/GraspPartialView-v0"
EXECUTION_TIMELINE = "execution"


@dataclass
class GraspEpisode:
    """What one grasp episode showed and did.

    Attributes:
        seed: the episode seed (it picks the object and the view).
        partial: (M, 3) the visible points (world frame).
        ground_truth: (K, 3) points on the complete surface (privileged).
        completed: (C, 3) the completed cloud, or ``None`` without a completion model.
        confidence: (C,) its per-point confidence.
        positions, rotations, widths, scores: the planner's candidates (best first).
        chosen: index of the executed candidate (``None`` when none was found).
        camera_pose: (4, 4) world-from-camera (OpenCV axes); intrinsics: (3, 3).
        info: the env's final ``info`` (outcome, lift height, object name, ...).
        frames: rendered execution frames (H, W, 3) uint8.
        hand: the env's gripper as drawn.
    """

    seed: int
    partial: np.ndarray
    ground_truth: np.ndarray
    completed: np.ndarray | None
    confidence: np.ndarray | None
    positions: np.ndarray
    rotations: np.ndarray
    widths: np.ndarray
    scores: np.ndarray
    chosen: int | None
    camera_pose: np.ndarray
    intrinsics: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)
    frames: list[np.ndarray] = field(default_factory=list)
    hand: HandGeometry = field(default_factory=HandGeometry)


def env_hand() -> HandGeometry:
    """The grasp env's Robotiq 2F-85 as :func:`~kdpe_gym.viz.logging.gripper_outline` draws
    it: its finger length, pad height and aperture, the centre at the pads' middle."""
    from kdpe_gym.grasping.gripper import HAND

    return HandGeometry(
        depth=HAND.finger_depth,
        height=2 * HAND.finger_half_height,
        max_width=HAND.max_width,
        tip_offset=HAND.centre_from_tip(),
    )


def run_grasp_episode(
    seed: int,
    completion: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    execute: bool = True,
    max_candidates: int = 40,
) -> GraspEpisode:
    """Play one grasp episode with the planner's best grasp (see the module docstring).

    ``completion`` is a trained completion checkpoint (``kdpe-gym complete train``); the
    planner then runs on the completed cloud, as the thesis' pipeline does.
    """
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)
    from kdpe_gym.grasping.planner import plan_grasps

    kwargs = {"render_mode": "rgb_array", **(env_kwargs or {})}
    try:
        env = gym.make(GRASP_ENV_ID, **kwargs)
    except gym.error.Error as err:
        raise InputError(f"cannot make {GRASP_ENV_ID}: {err}") from err
    try:
        observation, info = env.reset(seed=seed)
        base = env.unwrapped
        visible = int(info.get("num_visible", len(observation["points"])))
        partial = np.asarray(observation["points"][: max(visible, 0)], dtype=np.float64)
        camera_pose = np.asarray(observation["camera_pose"], dtype=np.float64)
        completed = confidence = None
        cloud, viewpoint = partial, camera_pose[:3, 3]
        if completion is not None:
            from kdpe_gym.grasping.completion.completers import completer_from_checkpoint

            result = completer_from_checkpoint(completion).complete(partial, seed=seed)
            completed, confidence = result.points, result.confidence
            if not result.empty:
                cloud, viewpoint = completed, None
        candidates = plan_grasps(
            cloud, viewpoint=viewpoint, table_height=info.get("table_height"), seed=seed
        )[:max_candidates]
        chosen = 0 if candidates else None
        frames: list[np.ndarray] = []
        if execute and candidates:
            _, _, _, _, info = env.step(candidates[0].action())
            frames = [np.asarray(f) for f in getattr(base, "execution_frames", [])]
        return GraspEpisode(
            seed=seed,
            partial=partial,
            ground_truth=np.asarray(base.ground_truth_points()),
            completed=completed,
            confidence=confidence,
            positions=np.array([c.centre for c in candidates]).reshape(-1, 3),
            rotations=np.array([c.rotation for c in candidates]).reshape(-1, 3, 3),
            widths=np.array([c.width for c in candidates]),
            scores=np.array([c.score for c in candidates]),
            chosen=chosen,
            camera_pose=camera_pose,
            intrinsics=np.asarray(observation["camera_intrinsics"], dtype=np.float64),
            info=dict(info),
            frames=frames,
            hand=env_hand(),
        )
    finally:
        env.close()


def log_grasp_episode(
    rec: rr.RecordingStream, episode: GraspEpisode, frame_stride: int = 2
) -> None:
    """Write ``episode`` to ``rec`` (entity paths in the module docstring); every
    ``frame_stride``-th execution frame is kept."""
    if frame_stride < 1:
        raise InputError(f"frame_stride must be at least 1, got {frame_stride}")
    log_world_frame(rec)
    partial_colors = np.tile([20, 20, 20], (len(episode.partial), 1))
    log_point_cloud(
        rec, "world/object/partial", episode.partial, partial_colors, radius=0.0015, static=True
    )
    truth_colors = np.tile([200, 200, 200], (len(episode.ground_truth), 1))
    log_point_cloud(
        rec,
        "world/object/ground_truth",
        episode.ground_truth,
        truth_colors,
        radius=0.001,
        static=True,
    )
    if episode.completed is not None and len(episode.completed):
        log_point_cloud(
            rec,
            "world/object/completed",
            episode.completed,
            confidence=episode.confidence,
            radius=0.0015,
            static=True,
        )
    rec.log(
        "world/camera",
        rr.Transform3D(translation=episode.camera_pose[:3, 3], mat3x3=episode.camera_pose[:3, :3]),
        rr.Pinhole(
            image_from_camera=episode.intrinsics,
            resolution=[2 * episode.intrinsics[0, 2], 2 * episode.intrinsics[1, 2]],
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=0.05,
        ),
        static=True,
    )
    if len(episode.positions):
        log_grasps(
            rec,
            "world/grasps",
            episode.positions,
            episode.rotations,
            episode.widths,
            episode.scores,
            chosen=episode.chosen,
            hand=episode.hand,
            static=True,
        )
    for index, frame in enumerate(episode.frames[::frame_stride]):
        rec.set_time(EXECUTION_TIMELINE, sequence=index * frame_stride)
        rec.log("execution/frame", rr.Image(frame).compress(jpeg_quality=85))
    keys = (
        "model_name",
        "family",
        "split",
        "view_index",
        "num_visible",
        "outcome",
        "is_success",
        "lift_height",
        "hold_time",
    )
    lines = [f"### grasp episode, seed {episode.seed}"]
    lines += [f"- {k}: {episode.info[k]}" for k in keys if k in episode.info]
    lines.append(f"- candidates: {len(episode.positions)}, executed: #{episode.chosen}")
    text = rr.TextDocument("\n".join(lines), media_type="text/markdown")
    rec.log("grasp/info", text, static=True)


def grasp_episode_png(path: str | Path, episode: GraspEpisode) -> Path:
    """:func:`~kdpe_gym.viz.static.grasp_png` of ``episode``, seen from 90° around from its
    camera, so the picture shows both the seen side and the side only the ground truth
    covers."""
    from kdpe_gym.viz.static import grasp_png

    offset = episode.camera_pose[:3, 3] - episode.ground_truth.mean(axis=0)
    return grasp_png(
        path,
        partial=episode.partial,
        completed=episode.completed,
        confidence=episode.confidence,
        ground_truth=episode.ground_truth,
        grasp_positions=episode.positions,
        grasp_rotations=episode.rotations,
        grasp_widths=episode.widths,
        grasp_scores=episode.scores,
        chosen=episode.chosen,
        hand=episode.hand,
        azimuth=float(np.degrees(np.arctan2(offset[1], offset[0]))) + 90.0,
    )
