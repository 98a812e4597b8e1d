"""Dataset views that ``lerobot-dataset-viz`` does not give: demonstrations overlaid in 3D.

``lerobot-dataset-viz`` (LeRobot's rerun viewer) plays one episode: its camera videos and
every state and action dimension as time series. It does not show where the end effector went,
nor several demonstrations at once, nor kdpe-gym's episode metadata (operator, skill tier,
filters). :func:`load_demo_tracks` reads those from a kdpe-gym LeRobot dataset and
:func:`log_demo_overlay` draws any number of demonstrations — of one dataset or several, e.g.
the ``ph`` and ``mh`` demonstrations of one scene seed — as 3D paths coloured by skill tier,
with the commanded targets, gripper closures, a marker moving on a shared ``frame`` timeline,
and optionally the scene's point cloud rendered from that seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from kdpe_gym.errors import InputError
from kdpe_gym.viz.logging import log_point_cloud, log_world_frame

TIER_COLORS: dict[str, tuple[int, int, int]] = {
    "proficient": (40, 110, 230),
    "better": (40, 170, 80),
    "okay": (240, 160, 30),
    "worse": (220, 50, 50),
}
"""Path colour of each operator skill tier (any other tier is grey)."""

FRAME_TIMELINE = "frame"


@dataclass(frozen=True)
class DemoTrack:
    """One demonstration as drawn.

    Attributes:
        dataset: the dataset folder's name; episode_index: the episode in it.
        task: the episode's task text; profile, operator, skill_tier, seed, filters: its
            kdpe-gym metadata (see :class:`kdpe_gym.manipulation.datasets.lerobot_io.EpisodeInfo`).
        eef: (T, 3) observed end-effector positions; opening: (T,) finger gap (metres).
        target: (T, 3) commanded positions; grip: (T,) commanded gripper (-1 open, +1 closed).
    """

    dataset: str
    episode_index: int
    task: str
    profile: str
    operator: str
    skill_tier: str
    seed: int
    filters: tuple[str, ...]
    eef: np.ndarray
    opening: np.ndarray
    target: np.ndarray
    grip: np.ndarray

    @property
    def name(self) -> str:
        """Entity-path-safe name: ``lift_mh/ep012``."""
        return f"{rr.escape_entity_path_part(self.dataset)}/ep{self.episode_index:03d}"

    def describe(self) -> str:
        """One markdown table row."""
        filters = ", ".join(self.filters) or "—"
        return (
            f"| {self.dataset} | {self.episode_index} | {self.profile} | {self.operator} | "
            f"{self.skill_tier} | {self.seed} | {len(self.eef)} | {filters} |"
        )


def dataset_task(root: str | Path) -> str | None:
    """The task name a kdpe-gym collection was made for (``None`` for other datasets)."""
    from kdpe_gym.manipulation.datasets.lerobot_io import read_marker

    collection = read_marker(root).get("collection") or {}
    task = collection.get("task")
    return None if task is None else str(task)


def load_demo_tracks(
    root: str | Path,
    episodes: Sequence[int] | None = None,
    filters: Sequence[str] | None = None,
    seed: int | None = None,
) -> list[DemoTrack]:
    """Demonstrations of the kdpe-gym LeRobot dataset at ``root``, read with LeRobot.

    ``episodes`` picks episode indices, ``filters`` keeps those matching every name (profile,
    tier, operator, robomimic mask; an unknown name raises listing the known ones), ``seed``
    keeps those collected on that scene seed.
    """
    from lerobot.utils.constants import ACTION, OBS_STATE

    from kdpe_gym.manipulation.datasets.lerobot_io import (
        filtered_episode_indices,
        open_dataset,
        split_filters,
    )

    root = Path(root)
    dataset = open_dataset(root)
    rows = list(dataset.meta.episodes)
    wanted = None if episodes is None else {int(e) for e in episodes}
    if filters:
        kept = set(filtered_episode_indices(root, list(filters)))
        wanted = kept if wanted is None else wanted & kept
    known = {int(r["episode_index"]) for r in rows}
    if episodes is not None:
        missing = sorted({int(e) for e in episodes} - known)
        if missing:
            raise InputError(f"{root} has no episode(s) {missing}; it has 0…{max(known)}")
    table = dataset.hf_dataset.with_format("arrow")
    tracks = []
    for row in rows:
        index = int(row["episode_index"])
        if wanted is not None and index not in wanted:
            continue
        if seed is not None and int(row.get("seed", -1)) != seed:
            continue
        part = table[int(row["dataset_from_index"]) : int(row["dataset_to_index"])]
        state = np.asarray(part.column(OBS_STATE).to_pylist(), dtype=np.float64)
        action = np.asarray(part.column(ACTION).to_pylist(), dtype=np.float64)
        tracks.append(
            DemoTrack(
                dataset=root.name,
                episode_index=index,
                task=str(row["tasks"][0]),
                profile=str(row.get("profile", "")),
                operator=str(row.get("operator", "")),
                skill_tier=str(row.get("skill_tier", "")),
                seed=int(row.get("seed", -1)),
                filters=split_filters(row.get("filters")),
                eef=state[:, :3],
                opening=state[:, 7] - state[:, 8],
                target=action[:, :3],
                grip=action[:, -1],
            )
        )
    return tracks


def log_demo_overlay(
    rec: rr.RecordingStream,
    tracks: Sequence[DemoTrack],
    path: str = "world/demos",
    animate: bool = True,
) -> None:
    """Draw demonstrations overlaid: per track ``{path}/<dataset>/epNNN/eef`` (the observed
    path, coloured by skill tier), ``…/target`` (commanded positions, thin), ``…/closed``
    (where the gripper was commanded closed) and, with ``animate``, ``…/now`` moving along the
    ``frame`` timeline; a markdown table of the tracks' metadata at ``demos/info``."""
    if not tracks:
        raise InputError("no demonstrations to draw (check --episodes, --filter and --seed)")
    log_world_frame(rec, path.split("/")[0])
    for track in tracks:
        color = TIER_COLORS.get(track.skill_tier, (150, 150, 150))
        entity = f"{path}/{track.name}"
        label = f"{track.dataset} #{track.episode_index} {track.operator} ({track.skill_tier})"
        rec.log(
            f"{entity}/eef",
            rr.LineStrips3D([track.eef], colors=[color], radii=0.002, labels=[label]),
            static=True,
        )
        rec.log(
            f"{entity}/target",
            rr.LineStrips3D([track.target], colors=[(*color, 110)], radii=0.0008),
            static=True,
        )
        closed = track.target[track.grip > 0]
        rec.log(
            f"{entity}/closed",
            rr.Points3D(closed, colors=[(30, 30, 30)], radii=0.003),
            static=True,
        )
        if animate:
            for t, position in enumerate(track.eef):
                rec.set_time(FRAME_TIMELINE, sequence=t)
                rec.log(f"{entity}/now", rr.Points3D([position], colors=[color], radii=0.007))
                rec.log(f"metrics/{track.name}/opening", rr.Scalars(float(track.opening[t])))
    header = (
        "| dataset | episode | profile | operator | skill tier | seed | frames | filters |\n"
        "|---|---:|---|---|---|---:|---:|---|"
    )
    legend = ", ".join(f"{tier}: rgb{rgb}" for tier, rgb in TIER_COLORS.items())
    text = "\n".join([header, *(t.describe() for t in tracks), "", f"Path colours — {legend}."])
    rec.log("demos/info", rr.TextDocument(text, media_type="text/markdown"), static=True)


def scene_cloud_of_seed(
    task: str,
    seed: int,
    cameras: Sequence[str] = ("agentview", "frontview", "sideview"),
    size: tuple[int, int] = (128, 128),
) -> tuple[np.ndarray, np.ndarray]:
    """The scene of ``task`` at ``seed`` (the demonstrations' start) as a point cloud:
    (M, 3) points and (M, 3) uint8 colours, cropped to the task's workspace."""
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)
    from kdpe_gym.viz.scene import capture_cameras, scene_point_cloud, workspace_bounds

    env_id = task if "/" in task or ":" in task else f"kdpe_gym/{task}-v0"
    try:
        env = gym.make(env_id, render_mode="rgb_array")
    except gym.error.Error as err:
        raise InputError(f"cannot make the scene env {env_id!r}: {err}; pass --task") from err
    try:
        env.reset(seed=seed)
        return scene_point_cloud(capture_cameras(env, cameras, size), workspace_bounds(env))
    finally:
        env.close()


def log_scene_cloud(rec: rr.RecordingStream, cloud: tuple[np.ndarray, np.ndarray]) -> None:
    """The scene cloud as a static ``world/scene/cloud``."""
    log_point_cloud(rec, "world/scene/cloud", *cloud, radius=0.003, static=True)
