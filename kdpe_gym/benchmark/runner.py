"""Run the planned episodes and append one record per finished episode to the store.

Episodes that share an agent (same column, method and repeat) run in one gymnasium vector env
of ``workers`` slots: each slot plays its episode and is restarted on the next pending one as
soon as it finishes. Every slot has its own agent, built from the method registry, so each
episode's numbers depend only on its :class:`~kdpe_gym.benchmark.plan.EpisodeSpec`, never on
which episodes run beside it. That is what makes a resumed run, a run with more workers and a
Ray run give the same records as an uninterrupted local one, in every env family.

A record holds the episode's spec, the guard's outcome (success at any step, steps, error,
wall time, video), the family's metrics from the env's final ``info`` (the family report's
``RECORD_INFO_KEYS``) and the agent's own ``episode_stats()``.
"""

from __future__ import annotations

import functools
import importlib
import math
import time
from collections import deque
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from kdpe_gym.benchmark.config import BenchConfig, CheckpointSpec
from kdpe_gym.benchmark.episode_guard import EpisodeGuard, raise_interrupt
from kdpe_gym.benchmark.families import family_for_env, family_spec
from kdpe_gym.benchmark.methods import method_spec
from kdpe_gym.benchmark.plan import EpisodeSpec
from kdpe_gym.contracts.agent import Agent, AgentContext

Sink = Callable[[dict[str, Any]], None]


def make_guarded_env(env_id: str, kwargs: dict[str, Any], plugins: tuple[str, ...] = ()) -> gym.Env:
    """``gym.make(env_id, **kwargs)`` wrapped in an :class:`EpisodeGuard` (picklable factory)."""
    import kdpe_gym  # noqa: F401  (registers the ids in spawned worker processes)
    from kdpe_gym.benchmark.methods import import_plugins

    import_plugins(plugins)
    # gymnasium's passive checker keeps the last reset's data and fails every later step of an
    # env whose reset once raised; the guard records such episodes, so the checker stays off.
    kwargs = {"disable_env_checker": True, **kwargs}
    return EpisodeGuard(gym.make(env_id, **kwargs))


def env_kwargs(config: BenchConfig, spec: EpisodeSpec | None = None) -> dict[str, Any]:
    """Keyword arguments of ``gym.make`` for one episode's column (or the run's defaults)."""
    kwargs: dict[str, Any] = {}
    env_ids = [spec.env_id] if spec else [config.env_id(t) for t in config.tasks]
    family = family_spec(family_for_env(env_ids[0]))
    kwargs.update(family.env_kwargs)
    for key, value in family.behaviour().env_kwargs(env_ids, config).items():
        if value is None:  # the family withdraws one of its defaults
            kwargs.pop(key, None)
        else:
            kwargs[key] = value
    column = None
    if spec is not None:
        kwargs.update(dict(spec.env_kwargs))
        column = CheckpointSpec(spec.task, spec.quality, spec.checkpoint, spec.env_kwargs)
    max_steps = config.max_steps_for(column) if column else config.max_steps
    if max_steps is not None and "max_episode_steps" not in kwargs:  # a column's own wins
        kwargs["max_episode_steps"] = max_steps
    if config.videos > 0 and family.videos:
        kwargs["render_mode"] = "rgb_array"
    kwargs.update(config.env_kwargs)
    return kwargs


def registered_horizon(env_id: str) -> int | None:
    """The ``max_episode_steps`` an id is registered with (``module:Id`` ids import module)."""
    if ":" in env_id:
        module, _, env_id = env_id.partition(":")
        importlib.import_module(module)
    return gym.spec(env_id).max_episode_steps


def video_path(run_dir: Path, spec: EpisodeSpec, config: BenchConfig) -> Path | None:
    """Where the episode's video goes, or ``None`` if it is not one of the recorded ones."""
    if spec.repeat != 0 or spec.episode >= config.videos:
        return None
    if not family_spec(family_for_env(spec.env_id)).videos:
        return None
    name = f"{spec.task}_{spec.quality}_{config.variant}_{spec.method}_ep{spec.episode:03d}.mp4"
    return run_dir / "videos" / name.replace("/", "-")


def _make_vector_env(
    spec: EpisodeSpec, config: BenchConfig, width: int, in_process: bool
) -> gym.vector.VectorEnv:
    factory = functools.partial(
        make_guarded_env, spec.env_id, env_kwargs(config, spec), config.plugins
    )
    mode = gym.vector.AutoresetMode.DISABLED
    if width == 1 or in_process:
        return gym.vector.SyncVectorEnv([factory] * width, autoreset_mode=mode, copy=True)
    return gym.vector.AsyncVectorEnv(
        [factory] * width, autoreset_mode=mode, context="spawn", shared_memory=False, copy=True
    )


def build_agents(spec: EpisodeSpec, config: BenchConfig, envs: list[gym.Env | None]) -> list[Agent]:
    """One agent per slot for ``spec``'s (column, method, repeat), built by the method's
    registry entry; privileged methods get their slot's in-process env."""
    method = method_spec(spec.method)
    column = CheckpointSpec(spec.task, spec.quality, spec.checkpoint, spec.env_kwargs)
    return [
        method.build(
            AgentContext(
                method=spec.method,
                artifact=config.artifact_for(spec.method, column),
                options=config.agent_options(),
                selector_seed=spec.selector_seed,
                env=env,
            )
        )
        for env in envs
    ]


def _json_safe(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    if isinstance(value, np.ndarray) and value.size <= 4096:
        return [_json_safe(v) for v in value.tolist()]
    if isinstance(value, list | tuple):  # e.g. every decision's choice of a 700-step episode
        return [_json_safe(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    return None


def _slot_row(space: gym.Space, batch: Any, b: int) -> Any:
    """Slot ``b`` of a batched observation of ``space`` (any nesting of Dict / Tuple).

    A view of that step's batch: the vector envs are built with ``copy=True``, so every step
    returns fresh arrays and no row an agent keeps is overwritten later (the runner itself
    never writes into observations)."""
    if isinstance(space, gym.spaces.Dict):
        return {key: _slot_row(sub, batch[key], b) for key, sub in space.spaces.items()}
    if isinstance(space, gym.spaces.Tuple):
        return tuple(_slot_row(sub, part, b) for sub, part in zip(space.spaces, batch, strict=True))
    return batch[b]


def _unbatch(space: gym.Space, batch: Any, width: int) -> list[Any]:
    """The per-slot observations of a batched one."""
    return [_slot_row(space, batch, b) for b in range(width)]


def run_group(
    specs: list[EpisodeSpec], config: BenchConfig, workers: int, run_dir: Path, sink: Sink
) -> None:
    """Run episodes that share one (column, method, repeat), handing each record to ``sink``
    as soon as its episode ends."""
    if not specs:
        return
    if len({s.group for s in specs}) != 1:
        raise ValueError("run_group needs episodes of one (env, checkpoint, method, repeat)")
    width = max(1, min(workers, len(specs)))
    method = method_spec(specs[0].method)
    venv = _make_vector_env(specs[0], config, width, in_process=method.privileged)
    try:
        envs = list(venv.envs) if method.privileged else [None] * width
        agents = build_agents(specs[0], config, envs)
        family = family_spec(family_for_env(specs[0].env_id))
        info_keys = family.record_info_keys()
        hooks = family.behaviour()
        horizon = env_kwargs(config, specs[0]).get("max_episode_steps") or registered_horizon(
            specs[0].env_id
        )
        action_space = venv.single_action_space
        placeholder = np.zeros(action_space.shape, dtype=action_space.dtype)
        pending = deque(specs)
        slots: list[EpisodeSpec | None] = [None] * width
        started = [0.0] * width
        obs: list[Any] = [None] * width

        def finish(b: int, info: dict[str, Any]) -> None:
            spec = slots[b]
            assert spec is not None
            record = spec.to_dict()
            record.update(
                column=hooks.column_label({**record, "variant": config.variant}),
                variant=config.variant,
                success=bool(info.get("success_any")) and not info.get("error"),
                steps=int(info.get("steps") or 0),
                terminated=bool(info.get("terminated")),
                truncated=bool(info.get("truncated")),
                error=info.get("error") or None,
                wall_time=time.perf_counter() - started[b],
                video=None,
                max_steps=horizon,
            )
            path = video_path(run_dir, spec, config)
            if path is not None and path.exists():
                record["video"] = str(path.relative_to(run_dir))
            for key in info_keys:
                record[key] = _json_safe(info.get(key))
            stats = getattr(agents[b], "episode_stats", None)
            if stats is not None:
                record.update({k: _json_safe(v) for k, v in stats().items()})
            slots[b] = None
            sink(record)

        def begin(b: int, spec: EpisodeSpec, info: dict[str, Any]) -> None:
            slots[b] = spec
            started[b] = time.perf_counter()
            agents[b].reset(seed=spec.env_seed, info=info)

        def start(b: int) -> None:
            spec = pending.popleft()
            started[b] = time.perf_counter()
            seeds: list[int | None] = [None] * width
            seeds[b] = spec.env_seed
            mask = np.zeros(width, dtype=bool)
            mask[b] = True
            path = video_path(run_dir, spec, config)
            options = {"reset_mask": mask, "video_path": str(path) if path else None}
            new_obs, infos = venv.reset(seed=seeds, options=options)
            obs[b] = _unbatch(venv.single_observation_space, new_obs, width)[b]
            info = _info_row(infos, b)
            begin(b, spec, info)
            if info.get("episode_end"):
                finish(b, info)

        # A vector env's first reset must include every slot; slots whose episode is filmed are
        # then reset again on their own (same seed, same scene) to pass the video path.
        first = [pending.popleft() for _ in range(width)]
        new_obs, infos = venv.reset(seed=[s.env_seed for s in first])
        obs[:] = _unbatch(venv.single_observation_space, new_obs, width)
        for b, spec in enumerate(first):
            if video_path(run_dir, spec, config) is not None:
                pending.appendleft(spec)
                start(b)
                continue
            info = _info_row(infos, b)
            begin(b, spec, info)
            if info.get("episode_end"):
                finish(b, info)

        while True:
            empty = [b for b in range(width) if slots[b] is None]
            if pending and empty:
                start(empty[0])
                continue
            active = [b for b in range(width) if slots[b] is not None]
            if not active:
                break
            actions = [placeholder] * width
            for b in list(active):
                try:
                    action = np.asarray(agents[b].act(obs[b]), dtype=action_space.dtype)
                    actions[b] = action.reshape(action_space.shape)
                except Exception as err:  # an agent crash ends this episode only
                    raise_interrupt(err)
                    finish(b, {"error": f"{type(err).__name__}: {err}"})
                    active.remove(b)
            step_obs, _, _, _, infos = venv.step(np.stack(actions))
            rows = _unbatch(venv.single_observation_space, step_obs, width)
            for b in active:
                obs[b] = rows[b]
                info = _info_row(infos, b)
                if info.get("episode_end"):
                    finish(b, info)
    finally:
        venv.close()


def _row(value: Any, infos: dict[str, Any], key: str, b: int) -> Any:
    """Entry ``b`` of a vector-env info array, or ``None`` where that env did not set it."""
    if value is None:
        return None
    mask = infos.get(f"_{key}")
    if mask is not None and not mask[b]:
        return None
    if isinstance(value, dict):
        return {k: _row(v, value, k, b) for k, v in value.items() if not k.startswith("_")}
    item = value[b]
    return item.item() if isinstance(item, np.generic) else item


def _info_row(infos: dict[str, Any], b: int) -> dict[str, Any]:
    return {k: _row(v, infos, k, b) for k, v in infos.items() if not k.startswith("_")}


def group_specs(specs: Iterable[EpisodeSpec]) -> list[list[EpisodeSpec]]:
    """Split specs into groups of one agent each, keeping the planned order."""
    groups: dict[tuple, list[EpisodeSpec]] = {}
    for spec in specs:
        groups.setdefault(spec.group, []).append(spec)
    return list(groups.values())


def set_torch_threads(threads: int) -> None:
    """The same CPU thread count in every executor, so float reductions agree bit for bit."""
    torch.set_num_threads(max(1, threads))
