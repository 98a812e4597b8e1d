"""Write and read demonstration datasets in LeRobot's own format (v3), with ``lerobot`` itself.

A dataset is built with ``LeRobotDataset.create`` / ``add_frame`` / ``save_episode`` /
``finalize`` and read back with ``LeRobotDataset(repo_id, root=...)``. This module adds three
things LeRobot leaves to its users:

- a fixed feature schema for robosuite demonstrations (state, object state, 10-D absolute
  action with named dimensions, optional cameras stored as video, rewards, dones, and optionally
  the flattened simulator state and the original delta actions of a robomimic file);
- episode-level metadata (``profile``, ``operator``, ``skill_tier``, ``seed``, ``filters``)
  written as extra columns of LeRobot's episode table, so ``LeRobotDataset(...,
  episode_filter=lambda ep: ep["skill_tier"] == "worse")`` works with LeRobot alone;
- atomic completion: the dataset is assembled in a hidden folder and moved into place only after
  ``finalize()``, and a marker (``meta/kdpe_gym.json``) says it is complete. A folder without the
  marker is never opened as a dataset.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.contracts.control import CONTROL_FREQUENCY_HZ
from kdpe_gym.contracts.features import (
    ACTION,
    DELTA_ACTION,
    DONE,
    OBS_ENV_STATE,
    OBS_STATE,
    REWARD,
    SIM_STATE,
    image_feature,
)
from kdpe_gym.errors import InputError

FPS = CONTROL_FREQUENCY_HZ
"""Frame rate of every dataset: the envs' control rate."""

MARKER_PATH = Path("meta") / "kdpe_gym.json"
MARKER_FORMAT = 1

STATE_NAMES: tuple[str, ...] = (
    "eef_pos_x",
    "eef_pos_y",
    "eef_pos_z",
    "eef_quat_x",
    "eef_quat_y",
    "eef_quat_z",
    "eef_quat_w",
    "gripper_qpos_0",
    "gripper_qpos_1",
)
"""``observation.state``: robomimic's ``robot0_eef_pos``, ``robot0_eef_quat`` (xyzw, w >= 0),
``robot0_gripper_qpos``."""

ACTION_NAMES: tuple[str, ...] = (
    "pos_x",
    "pos_y",
    "pos_z",
    "rot6d_r0c0",
    "rot6d_r0c1",
    "rot6d_r0c2",
    "rot6d_r1c0",
    "rot6d_r1c1",
    "rot6d_r1c2",
    "gripper",
)
"""``action``: absolute grip-site position (world frame), rotation 6D (first two rows of the
rotation matrix) and gripper command (-1 open, +1 closed)."""

DELTA_ACTION_NAMES: tuple[str, ...] = ("dx", "dy", "dz", "drx", "dry", "drz", "gripper")

EPISODE_COLUMNS: tuple[str, ...] = ("profile", "operator", "skill_tier", "seed", "filters")
"""Extra columns of LeRobot's episode table written by this module."""


@dataclass(frozen=True)
class EpisodeInfo:
    """Who produced an episode and how to reproduce it.

    ``profile`` is the dataset quality profile (``"ph"``, ``"mh"`` or a source name such as
    ``"robomimic"``), ``operator`` a stable operator name, ``skill_tier`` one of
    ``"proficient"``, ``"better"``, ``"okay"``, ``"worse"`` (or ``"unknown"``), ``seed`` the
    environment seed (-1 when unknown) and ``filters`` further filter keys the episode belongs to
    (robomimic ``mask/<filter>`` names; no commas).
    """

    profile: str
    operator: str
    skill_tier: str
    seed: int = -1
    filters: tuple[str, ...] = ()

    def filter_keys(self) -> tuple[str, ...]:
        """Every filter name that selects this episode: profile, tier, operator, masks."""
        keys = [self.profile, self.skill_tier, self.operator, *self.filters]
        return tuple(dict.fromkeys(k for k in keys if k))


@dataclass
class Episode:
    """One demonstration as arrays, frame ``t`` holding the observation before action ``t``.

    Shapes: ``state`` (T, 9), ``environment_state`` (T, E), ``action`` (T, 10), ``reward`` and
    ``done`` (T,), each image (T, H, W, 3) uint8, ``sim_state`` (T, S) MuJoCo flattened states,
    ``delta_action`` (T, 7) the original delta actions of a converted robomimic file. Both of
    the latter are stored as float64 (exact round trips); everything else as float32.
    """

    task: str
    state: np.ndarray
    environment_state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    info: EpisodeInfo
    images: Mapping[str, np.ndarray] = field(default_factory=dict)
    sim_state: np.ndarray | None = None
    delta_action: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.action.shape[0])


class DatasetError(InputError):
    """A dataset, file or episode that does not have the expected layout (bad input: the
    command line prints it as one line)."""


class OutputExistsError(InputError, FileExistsError):
    """The output folder or file already holds data; the message names the flag that replaces
    or continues it."""


@dataclass(frozen=True)
class DatasetSchema:
    """The per-dataset part of the feature layout, fixed by the first episode."""

    env_state_dim: int
    cameras: tuple[tuple[str, tuple[int, int]], ...] = ()
    sim_state_dim: int | None = None
    has_delta_action: bool = False
    env_state_names: tuple[str, ...] | None = None

    @classmethod
    def of(cls, episode: Episode, env_state_names: Sequence[str] | None = None) -> DatasetSchema:
        """The schema an episode implies (its dimensions, cameras and optional arrays)."""
        cams = tuple(
            (name, (int(img.shape[1]), int(img.shape[2])))
            for name, img in sorted(episode.images.items())
        )
        return cls(
            env_state_dim=int(np.asarray(episode.environment_state).shape[1]),
            cameras=cams,
            sim_state_dim=None if episode.sim_state is None else int(episode.sim_state.shape[1]),
            has_delta_action=episode.delta_action is not None,
            env_state_names=None if env_state_names is None else tuple(env_state_names),
        )

    def features(self) -> dict[str, dict[str, Any]]:
        """LeRobot's feature dictionary for this schema."""
        env_names = self.env_state_names or tuple(f"object_{i}" for i in range(self.env_state_dim))
        if len(env_names) != self.env_state_dim:
            raise DatasetError(
                f"{len(env_names)} environment-state names given for {self.env_state_dim} "
                "dimensions; pass one name per dimension or none"
            )
        feats: dict[str, dict[str, Any]] = {
            OBS_STATE: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": STATE_NAMES},
            OBS_ENV_STATE: {
                "dtype": "float32",
                "shape": (self.env_state_dim,),
                "names": list(env_names),
            },
            ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": ACTION_NAMES},
            REWARD: {"dtype": "float32", "shape": (1,), "names": None},
            DONE: {"dtype": "bool", "shape": (1,), "names": None},
        }
        for name, (h, w) in self.cameras:
            feats[image_feature(name)] = {
                "dtype": "video",
                "shape": (h, w, 3),
                "names": ["height", "width", "channels"],
            }
        if self.sim_state_dim is not None:
            feats[SIM_STATE] = {
                "dtype": "float64",
                "shape": (self.sim_state_dim,),
                "names": None,
            }
        if self.has_delta_action:
            feats[DELTA_ACTION] = {
                "dtype": "float64",
                "shape": (len(DELTA_ACTION_NAMES),),
                "names": DELTA_ACTION_NAMES,
            }
        return {
            k: {**v, "names": None if v["names"] is None else list(v["names"])}
            for k, v in feats.items()
        }

    def check(self, episode: Episode, index: int) -> None:
        """Raise :class:`DatasetError` naming the first array that breaks this schema."""
        t = len(episode)
        where = f"episode {index} (operator {episode.info.operator!r}, seed {episode.info.seed})"
        if t == 0:
            raise DatasetError(f"{where} has no frames; drop empty episodes before writing")
        expected: dict[str, tuple[np.ndarray | None, tuple[int, ...]]] = {
            "state": (episode.state, (t, len(STATE_NAMES))),
            "environment_state": (episode.environment_state, (t, self.env_state_dim)),
            "action": (episode.action, (t, len(ACTION_NAMES))),
            "reward": (episode.reward, (t,)),
            "done": (episode.done, (t,)),
        }
        if self.sim_state_dim is not None:
            expected["sim_state"] = (episode.sim_state, (t, self.sim_state_dim))
        if self.has_delta_action:
            expected["delta_action"] = (episode.delta_action, (t, len(DELTA_ACTION_NAMES)))
        for name, (array, shape) in expected.items():
            if array is None:
                raise DatasetError(f"{where} has no {name}, but the first episode had one")
            if tuple(np.shape(array)) != shape:
                hint = (
                    " (actions must be 10-D: position, rotation 6D, gripper)"
                    if name == "action"
                    else ""
                )
                raise DatasetError(
                    f"{where}: {name} has shape {tuple(np.shape(array))}, expected {shape}{hint}"
                )
        cams = dict(self.cameras)
        if set(episode.images) != set(cams):
            raise DatasetError(
                f"{where} has cameras {sorted(episode.images)}, expected {sorted(cams)}"
            )
        for name, img in episode.images.items():
            h, w = cams[name]
            if img.shape != (t, h, w, 3) or img.dtype != np.uint8:
                raise DatasetError(
                    f"{where}: camera {name!r} has {img.dtype} {img.shape}, expected uint8 "
                    f"{(t, h, w, 3)}"
                )


def _frames(episode: Episode, schema: DatasetSchema) -> Iterable[dict[str, Any]]:
    """LeRobot ``add_frame`` dictionaries, with LeRobot's exact dtypes."""
    state = np.asarray(episode.state, dtype=np.float32)
    env_state = np.asarray(episode.environment_state, dtype=np.float32)
    action = np.asarray(episode.action, dtype=np.float32)
    reward = np.asarray(episode.reward, dtype=np.float32)
    done = np.asarray(episode.done, dtype=bool)
    sim = None if episode.sim_state is None else np.asarray(episode.sim_state, dtype=np.float64)
    delta = (
        None if episode.delta_action is None else np.asarray(episode.delta_action, dtype=np.float64)
    )
    for t in range(len(episode)):
        frame: dict[str, Any] = {
            "task": episode.task,
            OBS_STATE: state[t],
            OBS_ENV_STATE: env_state[t],
            ACTION: action[t],
            REWARD: reward[t : t + 1],
            DONE: done[t : t + 1],
        }
        for name, img in episode.images.items():
            frame[image_feature(name)] = img[t]
        if schema.sim_state_dim is not None and sim is not None:
            frame[SIM_STATE] = sim[t]
        if schema.has_delta_action and delta is not None:
            frame[DELTA_ACTION] = delta[t]
        yield frame


def _episode_columns(info: EpisodeInfo) -> dict[str, Any]:
    return {
        "profile": info.profile,
        "operator": info.operator,
        "skill_tier": info.skill_tier,
        "seed": int(info.seed),
        # One comma-separated string: an all-empty list column would be typed list<null> by
        # pyarrow in one metadata batch and list<string> in the next, which LeRobot rejects.
        "filters": ",".join(info.filters),
    }


def _save_episode_with_columns(dataset: Any, info: EpisodeInfo) -> None:
    """``save_episode()`` with this module's columns added to the episode's metadata row.

    LeRobot 0.6.1 writes the dict handed to ``meta.save_episode`` as one row of its episode
    table but offers no argument for extra entries, so the call is wrapped for this one save.
    """
    meta = dataset.meta
    original = meta.save_episode
    columns = _episode_columns(info)

    def save_with_columns(
        episode_index: int,
        episode_length: int,
        episode_tasks: list[str],
        episode_stats: dict,
        episode_metadata: dict,
    ) -> None:
        original(
            episode_index,
            episode_length,
            episode_tasks,
            episode_stats,
            {**episode_metadata, **columns},
        )

    meta.save_episode = save_with_columns
    try:
        dataset.save_episode(parallel_encoding=False)
    finally:
        del meta.save_episode  # back to the class method


def _write_json_atomic(path: Path, payload: Mapping[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(payload, indent=2, sort_keys=True))
    os.replace(tmp, path)


LEROBOT_PARTS: tuple[str, ...] = ("data", "videos", "images", "meta")
"""The folders of a LeRobot dataset, in the order they are moved into place (meta last)."""


def write_dataset(
    episodes: Iterable[Episode],
    root: str | Path,
    *,
    repo_id: str,
    env_state_names: Sequence[str] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``episodes`` as a LeRobot dataset under ``root`` and mark it complete.

    ``root`` may exist (a collection keeps its staging files there) but must not already hold
    a dataset. The dataset is assembled in ``root/.kdpe_build`` and its folders are moved into
    ``root`` only after ``finalize()``; on any error the partial build is deleted, so nothing
    left behind looks complete. ``extra`` is stored in the completion marker
    (``meta/kdpe_gym.json``), e.g. the collection parameters or a robomimic ``env_args``.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    existing = [p for p in LEROBOT_PARTS if (root / p).exists()]
    if existing:
        raise OutputExistsError(
            f"{root} already holds dataset folders {existing}; choose another output folder or "
            "delete it (the collect command's --overwrite does this)"
        )
    root.mkdir(parents=True, exist_ok=True)
    build = root / ".kdpe_build"
    if build.exists():
        shutil.rmtree(build)
    iterator = iter(episodes)
    try:
        first = next(iterator)
    except StopIteration:
        raise DatasetError("no episodes to write; a dataset needs at least one") from None
    schema = DatasetSchema.of(first, env_state_names)
    try:
        dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=FPS,
            features=schema.features(),
            root=build,
            robot_type="panda",
            use_videos=True,
        )
        count = 0
        frames = 0
        try:
            for index, episode in enumerate(_chain(first, iterator)):
                schema.check(episode, index)
                for frame in _frames(episode, schema):
                    dataset.add_frame(frame)
                _save_episode_with_columns(dataset, episode.info)
                count += 1
                frames += len(episode)
        finally:
            dataset.finalize()
        marker = {
            "format": MARKER_FORMAT,
            "complete": True,
            "repo_id": repo_id,
            "episodes": count,
            "frames": frames,
            "cameras": [name for name, _ in schema.cameras],
            **(dict(extra) if extra else {}),
        }
        _write_json_atomic(build / MARKER_PATH, marker)
        for part in LEROBOT_PARTS:
            if (build / part).exists():
                os.replace(build / part, root / part)
    except BaseException:
        for part in LEROBOT_PARTS:
            # Parts already moved belong to this failed build: remove them too.
            if (root / part).exists() and not (build / part).exists():
                shutil.rmtree(root / part)
        shutil.rmtree(build, ignore_errors=True)
        raise
    shutil.rmtree(build, ignore_errors=True)
    return root


def _chain(first: Episode, rest: Iterable[Episode]) -> Iterable[Episode]:
    yield first
    yield from rest


def read_marker(root: str | Path) -> dict[str, Any]:
    """The completion marker of the dataset at ``root``; raises if it is missing or incomplete."""
    root = Path(root)
    path = root / MARKER_PATH
    if not root.is_dir():
        raise DatasetError(
            f"dataset folder {root} does not exist; pass the folder written by `kdpe-gym "
            "collect` or `kdpe-gym convert robomimic`"
        )
    if not path.is_file():
        raise DatasetError(
            f"{root} is not a complete kdpe-gym dataset (no {MARKER_PATH}); if a collection was "
            "interrupted, rerun `kdpe-gym collect` with the same arguments and --resume"
        )
    marker = json.loads(path.read_text())
    if not marker.get("complete"):
        raise DatasetError(f"{root} is marked incomplete; rerun the collection with --resume")
    return marker


def is_complete(root: str | Path) -> bool:
    """Whether ``root`` holds a finished dataset written by :func:`write_dataset`."""
    try:
        read_marker(root)
    except DatasetError:
        return False
    return True


TIERS: tuple[str, ...] = ("proficient", "better", "okay", "worse")


def split_filters(value: str | None) -> tuple[str, ...]:
    """The filter keys stored in an episode row's ``filters`` column (comma-separated)."""
    return tuple(f for f in (value or "").split(",") if f)


def episode_filter(names: str | Sequence[str]) -> Callable[[dict], bool]:
    """A predicate over LeRobot episode rows that keeps episodes matching *every* name.

    A name matches a profile (``"ph"``, ``"mh"``), a skill tier (``"better"``, ``"okay"``,
    ``"worse"``, ``"proficient"``), an operator name or a robomimic filter key. Pass it as
    ``LeRobotDataset(..., episode_filter=episode_filter(["mh", "worse"]))``.
    """
    wanted = (names,) if isinstance(names, str) else tuple(names)

    def keep(row: dict) -> bool:
        keys = set(split_filters(row.get("filters")))
        keys.update(str(row.get(c, "")) for c in ("profile", "skill_tier", "operator"))
        return all(name in keys for name in wanted)

    return keep


def available_filters(root: str | Path) -> list[str]:
    """Every filter name some episode of the dataset at ``root`` matches, sorted."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    marker = read_marker(root)
    meta = LeRobotDatasetMetadata(marker["repo_id"], root=Path(root))
    meta.ensure_readable()
    names: set[str] = set()
    for row in meta.episodes:
        names.update(split_filters(row.get("filters")))
        names.update(str(row.get(c, "")) for c in ("profile", "skill_tier", "operator"))
    names.discard("")
    return sorted(names)


def _checked_filter(root: str | Path, filters: str | Sequence[str]) -> Callable[[dict], bool]:
    """:func:`episode_filter` for ``filters`` after checking every name exists in the dataset."""
    wanted = (filters,) if isinstance(filters, str) else tuple(filters)
    known = available_filters(root)
    unknown = [w for w in wanted if w not in known]
    if unknown:
        raise DatasetError(f"unknown episode filter(s) {unknown} for {root}; known: {known}")
    return episode_filter(wanted)


def filtered_episode_indices(root: str | Path, filters: str | Sequence[str]) -> list[int]:
    """Indices of the episodes matching every name in ``filters`` (for LeRobot's
    ``--dataset.episodes``); an unknown name raises with the list of known ones."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    keep = _checked_filter(root, filters)
    meta = LeRobotDatasetMetadata(read_marker(root)["repo_id"], root=Path(root))
    meta.ensure_readable()
    return [int(row["episode_index"]) for row in meta.episodes if keep(row)]


def action_chunk_timestamps(
    horizon: int = 16, n_obs_steps: int = 2, fps: int = FPS, *, image_keys: Sequence[str] = ()
) -> dict[str, list[float]]:
    """``delta_timestamps`` for Diffusion Policy training: ``n_obs_steps`` observations ending
    at the current frame and an action chunk of ``horizon`` steps starting at the first of
    them. Past the episode's end LeRobot repeats the last frame and sets ``action_is_pad``."""
    if horizon < 1 or n_obs_steps < 1:
        raise ValueError(f"horizon ({horizon}) and n_obs_steps ({n_obs_steps}) must be >= 1")
    obs = [(i - n_obs_steps + 1) / fps for i in range(n_obs_steps)]
    stamps = {OBS_STATE: obs, OBS_ENV_STATE: obs}
    for key in image_keys:
        stamps[key] = obs
    stamps[ACTION] = [(i - n_obs_steps + 1) / fps for i in range(horizon)]
    return stamps


def open_dataset(
    root: str | Path,
    *,
    filters: str | Sequence[str] | None = None,
    delta_timestamps: Mapping[str, list[float]] | None = None,
    episodes: Sequence[int] | None = None,
) -> Any:
    """Open the finished dataset at ``root`` with ``LeRobotDataset`` (offline, pyav decoding).

    ``filters`` selects episodes by profile, tier, operator or robomimic filter key (all must
    match); an unknown name raises with the list of known ones.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    marker = read_marker(root)
    predicate = None if filters is None else _checked_filter(root, filters)
    return LeRobotDataset(
        marker["repo_id"],
        root=Path(root),
        episodes=None if episodes is None else list(episodes),
        episode_filter=predicate,
        delta_timestamps=None if delta_timestamps is None else dict(delta_timestamps),
        video_backend="pyav",
    )


def load_episodes(root: str | Path) -> list[Episode]:
    """Every episode of the dataset at ``root`` as arrays (images decoded from video as uint8).

    Used for export and for tests; reads the parquet data through LeRobot's reader.
    """
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    marker = read_marker(root)
    meta = LeRobotDatasetMetadata(marker["repo_id"], root=Path(root))
    meta.ensure_readable()
    dataset = LeRobotDataset(
        marker["repo_id"], root=Path(root), video_backend="pyav", return_uint8=True
    )
    # Arrow, not the numpy formatter: the latter returns float64 columns as float32.
    table = dataset.hf_dataset.with_format("arrow")
    cams = list(marker.get("cameras", []))
    result = []
    for row in meta.episodes:
        start, stop = int(row["dataset_from_index"]), int(row["dataset_to_index"])
        part = table[start:stop]
        columns = set(part.column_names)
        images = {}
        for cam in cams:
            frames = [dataset[i][image_feature(cam)] for i in range(start, stop)]
            images[cam] = np.stack([np.asarray(f).transpose(1, 2, 0) for f in frames])
        info = EpisodeInfo(
            profile=str(row["profile"]),
            operator=str(row["operator"]),
            skill_tier=str(row["skill_tier"]),
            seed=int(row["seed"]),
            filters=split_filters(row["filters"]),
        )
        result.append(
            Episode(
                task=str(row["tasks"][0]),
                state=_column(part, OBS_STATE, np.float32),
                environment_state=_column(part, OBS_ENV_STATE, np.float32),
                action=_column(part, ACTION, np.float32),
                reward=_column(part, REWARD, np.float32).reshape(-1),
                done=_column(part, DONE, np.bool_).reshape(-1),
                info=info,
                images=images,
                sim_state=(_column(part, SIM_STATE, np.float64) if SIM_STATE in columns else None),
                delta_action=(
                    _column(part, DELTA_ACTION, np.float64) if DELTA_ACTION in columns else None
                ),
            )
        )
    return result


def _column(table: Any, key: str, dtype: type) -> np.ndarray:
    """One column of a pyarrow table as a numpy array of ``dtype``, exactly as stored."""
    return np.asarray(table.column(key).to_pylist(), dtype=dtype)
