"""Run the planned episodes and append one record per finished episode to the store.

Episodes that share a policy (same checkpoint, method and repeat) run in one gymnasium vector
env of ``workers`` slots: each slot plays its episode and is restarted on the next pending one
as soon as it finishes. Every slot has its own :class:`~kdpe_gym.wrappers.policies.SelectionPolicy`
over one shared model, so each decision samples its population in a batch of its own: an
episode's numbers depend only on its :class:`~kdpe_gym.benchmark.plan.EpisodeSpec`, never on
which episodes run beside it. That is what makes a resumed run, a run with more workers and a
Ray run give the same records as an uninterrupted local one.
"""

from __future__ import annotations

import functools
import time
from collections import deque
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from kdpe_gym.benchmark.config import BenchConfig
from kdpe_gym.benchmark.episode_guard import EpisodeGuard
from kdpe_gym.benchmark.plan import EpisodeSpec

Sink = Callable[[dict[str, Any]], None]


def make_guarded_env(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    """``gym.make(env_id, **kwargs)`` wrapped in an :class:`EpisodeGuard` (picklable factory)."""
    import kdpe_gym  # noqa: F401  (registers the ids in spawned worker processes)

    return EpisodeGuard(gym.make(env_id, **kwargs))


def env_kwargs(config: BenchConfig) -> dict[str, Any]:
    """Keyword arguments of ``gym.make`` for this run."""
    kwargs: dict[str, Any] = {}
    if any(config.env_id(t).startswith("kdpe_gym/") for t in config.tasks):
        kwargs.update(obs_mode=config.obs_mode, action_mode="abs_rot6d")
    if config.max_steps is not None:
        kwargs["max_episode_steps"] = config.max_steps
    if config.videos > 0:
        kwargs["render_mode"] = "rgb_array"
    kwargs.update(config.env_kwargs)
    return kwargs


def video_path(run_dir: Path, spec: EpisodeSpec, config: BenchConfig) -> Path | None:
    """Where the episode's video goes, or ``None`` if it is not one of the recorded ones."""
    if spec.repeat != 0 or spec.episode >= config.videos:
        return None
    name = f"{spec.task}_{spec.quality}_{config.variant}_{spec.method}_ep{spec.episode:03d}.mp4"
    return run_dir / "videos" / name.replace("/", "-")


def _make_vector_env(spec: EpisodeSpec, config: BenchConfig, width: int) -> gym.vector.VectorEnv:
    factory = functools.partial(make_guarded_env, spec.env_id, env_kwargs(config))
    mode = gym.vector.AutoresetMode.DISABLED
    if width == 1:
        return gym.vector.SyncVectorEnv([factory], autoreset_mode=mode)
    return gym.vector.AsyncVectorEnv(
        [factory] * width, autoreset_mode=mode, context="spawn", shared_memory=False
    )


def _make_policies(spec: EpisodeSpec, config: BenchConfig, width: int):
    from kdpe_gym.selection import make_selector
    from kdpe_gym.wrappers.policies import SelectionPolicy
    from kdpe_gym.wrappers.sampler import DiffusionPopulationSampler

    sampler = DiffusionPopulationSampler.from_pretrained(
        spec.checkpoint, config.sampler.scheduler, config.sampler.steps, config.device
    )
    return [
        SelectionPolicy(
            sampler,
            make_selector(spec.method, seed=spec.selector_seed),
            population_size=config.population,
            seed=spec.env_seed,
            selection_seed=spec.selector_seed,
        )
        for _ in range(width)
    ]


def _selection_stats(records: list) -> dict[str, float | int | None]:
    if not records:
        return {
            "decisions": 0,
            "choices": [],
            "score_chosen_mean": None,
            "score_gap_mean": None,
            "population_spread_mean": None,
        }
    summaries = [r.summary() for r in records]
    return {
        "decisions": len(records),
        "choices": [int(r.index) for r in records],
        "score_chosen_mean": float(np.mean([s["score_chosen"] for s in summaries])),
        "score_gap_mean": float(np.mean([s["score_max"] - s["score_min"] for s in summaries])),
        "population_spread_mean": float(np.mean([s["spread_pos"] for s in summaries])),
    }


def run_group(
    specs: list[EpisodeSpec], config: BenchConfig, workers: int, run_dir: Path, sink: Sink
) -> None:
    """Run episodes that share one (checkpoint, method, repeat), handing each record to ``sink``
    as soon as its episode ends."""
    if not specs:
        return
    if len({s.group for s in specs}) != 1:
        raise ValueError("run_group needs episodes of one (env, checkpoint, method, repeat)")
    width = max(1, min(workers, len(specs)))
    policies = _make_policies(specs[0], config, width)
    venv = _make_vector_env(specs[0], config, width)
    action_dim = int(np.prod(venv.single_action_space.shape))
    try:
        pending = deque(specs)
        slots: list[EpisodeSpec | None] = [None] * width
        started = [0.0] * width
        obs: dict[str, np.ndarray] = {}

        def finish(b: int, info: dict[str, Any]) -> None:
            spec = slots[b]
            assert spec is not None
            record = spec.to_dict()
            record.update(
                variant=config.variant,
                success=bool(info.get("success_any")) and not info.get("error"),
                steps=int(info.get("steps") or 0),
                terminated=bool(info.get("terminated")),
                truncated=bool(info.get("truncated")),
                error=info.get("error") or None,
                wall_time=time.perf_counter() - started[b],
                video=None,
            )
            path = video_path(run_dir, spec, config)
            if path is not None and path.exists():
                record["video"] = str(path.relative_to(run_dir))
            record.update(_selection_stats(policies[b].records))
            slots[b] = None
            sink(record)

        def begin(b: int, spec: EpisodeSpec) -> None:
            slots[b] = spec
            policies[b].reset(seed=spec.env_seed)
            started[b] = time.perf_counter()

        def start(b: int) -> None:
            spec = pending.popleft()
            begin(b, spec)
            seeds: list[int | None] = [None] * width
            seeds[b] = spec.env_seed
            mask = np.zeros(width, dtype=bool)
            mask[b] = True
            path = video_path(run_dir, spec, config)
            options = {"reset_mask": mask, "video_path": str(path) if path else None}
            new_obs, infos = venv.reset(seed=seeds, options=options)
            for key, value in new_obs.items():
                obs[key][b] = value[b]
            if _row(infos.get("episode_end"), infos, "episode_end", b):
                finish(b, _info_row(infos, b))

        # A vector env's first reset must include every slot; slots whose episode is filmed are
        # then reset again on their own (same seed, same scene) to pass the video path.
        first = [pending.popleft() for _ in range(width)]
        new_obs, infos = venv.reset(seed=[s.env_seed for s in first])
        obs.update({key: value.copy() for key, value in new_obs.items()})
        for b, spec in enumerate(first):
            if video_path(run_dir, spec, config) is not None:
                pending.appendleft(spec)
                start(b)
                continue
            begin(b, spec)
            if _row(infos.get("episode_end"), infos, "episode_end", b):
                finish(b, _info_row(infos, b))

        while True:
            empty = [b for b in range(width) if slots[b] is None]
            if pending and empty:
                start(empty[0])
                continue
            active = [b for b in range(width) if slots[b] is not None]
            if not active:
                break
            actions = np.zeros((width, action_dim), dtype=np.float32)
            for b in list(active):
                try:
                    actions[b] = policies[b].act({k: v[b] for k, v in obs.items()})
                except Exception as err:  # a policy crash ends this episode only
                    finish(b, {"error": f"{type(err).__name__}: {err}"})
                    active.remove(b)
            step_obs, _, _, _, infos = venv.step(actions)
            for key, value in step_obs.items():
                obs[key][active] = value[active]
            for b in active:
                if _row(infos.get("episode_end"), infos, "episode_end", b):
                    finish(b, _info_row(infos, b))
    finally:
        venv.close()


def _row(value: Any, infos: dict[str, Any], key: str, b: int) -> Any:
    """Entry ``b`` of a vector-env info array, or ``None`` where that env did not set it."""
    if value is None:
        return None
    mask = infos.get(f"_{key}")
    if mask is not None and not mask[b]:
        return None
    item = value[b]
    return item.item() if isinstance(item, np.generic) else item


def _info_row(infos: dict[str, Any], b: int) -> dict[str, Any]:
    return {k: _row(v, infos, k, b) for k, v in infos.items() if not k.startswith("_")}


def group_specs(specs: Iterable[EpisodeSpec]) -> list[list[EpisodeSpec]]:
    """Split specs into groups of one policy each, keeping the planned order."""
    groups: dict[tuple, list[EpisodeSpec]] = {}
    for spec in specs:
        groups.setdefault(spec.group, []).append(spec)
    return list(groups.values())


def set_torch_threads(threads: int) -> None:
    """The same CPU thread count in every executor, so float reductions agree bit for bit."""
    torch.set_num_threads(max(1, threads))
