"""Resumable collection of scripted demonstrations into a LeRobot dataset.

The output folder holds, while collecting:

- ``kdpe_collection.json``: the collection's parameters (task, profile, episodes, images,
  seed), written once, atomically;
- ``.staging/episode_NNNNNN.npz``: one file per kept (successful) demonstration, written
  atomically (temporary file, then rename) as soon as the episode ends.

Attempt ``k`` uses environment seed ``seed + k`` and the operator whose turn it is (the mh
operators take turns by kept episode), so the sequence of attempts is a pure function of the
parameters. An interrupted collection therefore resumes by reading the staged files: the next
attempt is the one after the last kept episode, and the finished dataset is the same as an
uninterrupted run's. Once every episode is staged, the LeRobot dataset is written (see
:func:`kdpe_gym.manipulation.datasets.lerobot_io.write_dataset`: built aside, moved in after
``finalize()``, then marked complete) and the staging files are deleted.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.contracts.observations import OBJECT_KEY, ROBOT_STATE_KEYS, image_key
from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.datasets.experts.operators import NO_PAUSE_FILTER, PROFILES, operators
from kdpe_gym.manipulation.datasets.lerobot_io import (
    LEROBOT_PARTS,
    Episode,
    EpisodeInfo,
    is_complete,
    write_dataset,
)
from kdpe_gym.registry import instruction_for

STATE_FILE = "kdpe_collection.json"
STAGING = ".staging"


@dataclass(frozen=True)
class CollectionConfig:
    """The parameters that determine a collection (and must match to resume it)."""

    task: str
    profile: str
    episodes: int
    seed: int = 0
    images: bool = False
    cameras: tuple[str, ...] = ()
    image_size: int = 84
    horizon: int | None = None
    max_attempts: int | None = None
    """Give up after this many attempts (default: 3 × episodes + 20)."""
    pauses: bool = True
    """``False``: the operators never pause (``operators(profile, pauses=False)``)."""

    def attempt_budget(self) -> int:
        """How many attempts may be made before the collection fails."""
        return self.max_attempts if self.max_attempts is not None else 3 * self.episodes + 20

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dictionary of these parameters."""
        payload = asdict(self)
        payload["cameras"] = list(self.cameras)
        if self.pauses:
            # Omitted at its default, so collections without the option keep their files.
            del payload["pauses"]
        return payload

    @classmethod
    def from_json(cls, payload: dict[str, Any]) -> CollectionConfig:
        """The inverse of :meth:`to_json`."""
        return cls(**{**payload, "cameras": tuple(payload.get("cameras", ()))})


class CollectionError(InputError, RuntimeError):
    """A collection that cannot start, resume or finish; the message says what to do (the
    command line prints it as one line)."""


def _atomic_write_bytes(path: Path, write: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as handle:
        write(handle)
    os.replace(tmp, path)


def _staged(out: Path) -> list[Path]:
    return sorted((out / STAGING).glob("episode_*.npz"))


def _stage_episode(out: Path, index: int, arrays: dict[str, np.ndarray]) -> None:
    path = out / STAGING / f"episode_{index:06d}.npz"
    _atomic_write_bytes(path, lambda handle: np.savez_compressed(handle, **arrays))


def _prepare(out: Path, config: CollectionConfig, *, resume: bool, overwrite: bool) -> bool:
    """Create, clean or check ``out``; True when a complete dataset is already there."""
    if resume and overwrite:
        raise CollectionError("--resume and --overwrite exclude each other; pick one")
    state = out / STATE_FILE
    if out.exists() and not out.is_dir():
        raise CollectionError(f"--out {out} is a file; pass a folder for the dataset")
    if out.exists() and any(out.iterdir()):
        if overwrite:
            shutil.rmtree(out)
        elif not resume:
            raise CollectionError(
                f"{out} already exists and is not empty; pass --resume to continue its "
                "collection or --overwrite to delete it and start again"
            )
        else:
            if not state.is_file():
                raise CollectionError(
                    f"{out} has no {STATE_FILE}, so it is not a collection to resume; choose "
                    "another folder or pass --overwrite"
                )
            previous = CollectionConfig.from_json(json.loads(state.read_text()))
            if previous != config:
                changed = {
                    k: (v, getattr(config, k))
                    for k, v in asdict(previous).items()
                    if getattr(config, k) != v
                }
                raise CollectionError(
                    f"cannot resume {out}: parameters differ from the original run "
                    f"(name: (original, now)) {changed}; rerun with the original ones"
                )
            if is_complete(out):
                return True
            # A build interrupted by a hard kill may have left dataset folders: rebuild them.
            for part in LEROBOT_PARTS:
                if (out / part).exists():
                    shutil.rmtree(out / part)
            shutil.rmtree(out / ".kdpe_build", ignore_errors=True)
    elif resume and not state.is_file():
        raise CollectionError(f"nothing to resume in {out}; run without --resume")
    (out / STAGING).mkdir(parents=True, exist_ok=True)
    if not state.is_file():
        payload = json.dumps(config.to_json(), indent=2, sort_keys=True).encode()
        _atomic_write_bytes(state, lambda handle: handle.write(payload))
    return False


def _rollout_arrays(
    rollout: Any, operator_name: str, tier: str, seed: int, attempt: int, cameras: Sequence[str]
) -> dict[str, np.ndarray]:
    obs = rollout.observations
    arrays = {key: obs[key] for key in (*ROBOT_STATE_KEYS, OBJECT_KEY)}
    for camera in cameras:
        arrays[image_key(camera)] = obs[image_key(camera)]
    arrays.update(
        actions=rollout.actions,
        rewards=rollout.rewards,
        sim_states=rollout.sim_states,
        operator=np.array(operator_name),
        tier=np.array(tier),
        seed=np.array(seed),
        attempt=np.array(attempt),
    )
    return arrays


def _episode_from_stage(
    path: Path, config: CollectionConfig, env_state_names: Sequence[str] | None
) -> Episode:
    with np.load(path, allow_pickle=False) as data:
        length = int(data["actions"].shape[0])
        done = np.zeros(length, dtype=bool)
        done[-1] = True
        return Episode(
            task=instruction_for(config.task),
            state=np.concatenate([data[k] for k in ROBOT_STATE_KEYS], axis=1).astype(np.float32),
            environment_state=data[OBJECT_KEY].astype(np.float32),
            action=data["actions"].astype(np.float32),
            reward=data["rewards"].astype(np.float32),
            done=done,
            info=EpisodeInfo(
                profile=config.profile,
                operator=str(data["operator"]),
                skill_tier=str(data["tier"]),
                seed=int(data["seed"]),
                filters=() if config.pauses else (NO_PAUSE_FILTER,),
            ),
            images={c: data[image_key(c)] for c in config.cameras} if config.images else {},
            sim_state=data["sim_states"].astype(np.float64),
        )


def _object_names(env: Any) -> list[str] | None:
    """Names of the ``object`` observation's dimensions (``cube_pos_0`` ...), if known."""
    u = env.unwrapped
    keys = getattr(u, "_object_keys", None)
    if not keys:
        return None
    raw = u.robosuite_env._get_observations(force_update=True)
    names = []
    for key in keys:
        size = int(np.atleast_1d(raw[key]).size)
        names += [f"{key}_{i}" for i in range(size)] if size > 1 else [key]
    return names


def _check_numbers(config: CollectionConfig) -> None:
    """Raise :class:`CollectionError` for a count, size or seed out of range."""
    limits = {"episodes": 1, "seed": 0, "image_size": 8, "horizon": 1, "max_attempts": 1}
    for name, least in limits.items():
        value = getattr(config, name)
        if value is not None and value < least:
            flag = "--" + name.replace("_", "-")
            raise CollectionError(f"{flag} must be >= {least}, got {value}")


def collect(
    config: CollectionConfig,
    out: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    on_progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Collect ``config.episodes`` successful demonstrations into a LeRobot dataset at ``out``.

    Refuses an existing non-empty ``out`` unless ``resume`` (continue a collection with the same
    parameters) or ``overwrite`` (delete it first). ``on_progress`` is called with (accepted,
    wanted) after every accepted demonstration. Returns ``out``.
    """
    from tqdm import tqdm

    from kdpe_gym.manipulation.datasets.experts import script_for
    from kdpe_gym.manipulation.datasets.experts.rollout import default_horizon, make_env, run_expert
    from kdpe_gym.registry import task_spec

    if config.profile not in PROFILES:
        raise CollectionError(f"unknown profile {config.profile!r}; use one of {list(PROFILES)}")
    _check_numbers(config)
    task = task_spec(config.task).name  # raises naming the known tasks
    script_for(task)  # raises naming the tasks that have an expert
    if config.images and not config.cameras:
        config = CollectionConfig(**{**asdict(config), "cameras": task_spec(task).cameras})
    out = Path(out)
    if _prepare(out, config, resume=resume, overwrite=overwrite):
        return out
    team = operators(config.profile, pauses=config.pauses)
    staged = _staged(out)
    accepted = len(staged)
    attempt = 0
    if staged:
        with np.load(staged[-1], allow_pickle=False) as last:
            attempt = int(last["attempt"]) + 1
    horizon = config.horizon or default_horizon(task, config.profile)
    cameras = config.cameras if config.images else ()
    env = make_env(task, cameras=cameras, image_size=config.image_size, horizon=horizon)
    names = _object_names(env)
    budget = config.attempt_budget()
    bar = tqdm(
        total=config.episodes,
        initial=accepted,
        unit="demo",
        desc=f"{task} {config.profile}",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        while accepted < config.episodes:
            if attempt >= budget:
                raise CollectionError(
                    f"{task}/{config.profile}: only {accepted} successful demos in {attempt} "
                    f"attempts (budget {budget}); the expert fails too often here - raise "
                    "max_attempts or report the failing seeds"
                )
            operator = team[accepted % len(team)]
            seed = config.seed + attempt
            rollout = run_expert(env, task, operator, seed)
            if rollout.success:
                _stage_episode(
                    out,
                    accepted,
                    _rollout_arrays(rollout, operator.name, operator.tier, seed, attempt, cameras),
                )
                accepted += 1
                bar.update(1)
                if on_progress is not None:
                    on_progress(accepted, config.episodes)
            attempt += 1
            bar.set_postfix(attempts=attempt, success=f"{accepted / max(attempt, 1):.0%}")
    finally:
        bar.close()
        env.close()
    write_dataset(
        _staged_episodes(out, config, names),
        out,
        repo_id=f"kdpe_gym/{task}_{config.profile}",
        env_state_names=names,
        extra={"collection": config.to_json(), "attempts": attempt},
    )
    shutil.rmtree(out / STAGING, ignore_errors=True)
    return out


def _staged_episodes(
    out: Path, config: CollectionConfig, names: Sequence[str] | None
) -> Iterator[Episode]:
    for path in _staged(out):
        yield _episode_from_stage(path, config, names)
