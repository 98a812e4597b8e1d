"""A wrapper that lets a vector env run one benchmark episode per slot, safely.

In a benchmark each vector-env slot plays exactly the episode it is given, then waits for the
runner to start the next one. :class:`EpisodeGuard` makes that possible:

- the end of an episode is reported in ``info`` (``episode_end``, ``terminated``,
  ``truncated``) instead of the step's flags, so the vector env never auto-resets a slot; after
  the end the slot is frozen (steps return the last observation without simulating);
- an exception raised by the env becomes ``info["error"]`` and ends the episode, so one
  crashing episode is recorded instead of killing the run; an interrupt (``SystemExit`` from
  SIGTERM, ``KeyboardInterrupt``) is re-raised even when compiled code (numba, MuJoCo) has
  wrapped it in a ``SystemError``, so a stopped run leaves that episode unrecorded for
  ``--resume`` instead of recording it as a crash;
- success at any step is remembered (``info["success_any"]``), as the thesis counts it;
- with ``reset(options={"video_path": PATH})`` the episode is rendered and written as an MP4
  by this process (frames never travel between processes).
"""

from __future__ import annotations

import traceback
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np


def raise_interrupt(err: BaseException) -> None:
    """Re-raise the interrupt (``SystemExit``, ``KeyboardInterrupt``) behind ``err``, if any.

    A signal handler's exception raised while compiled code runs comes back as a
    ``SystemError`` ("returned a result with an exception set") whose cause is the interrupt.
    """
    seen = set()
    cause: BaseException | None = err
    while cause is not None and id(cause) not in seen:
        if not isinstance(cause, Exception):
            raise cause
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__


class EpisodeGuard(gym.Wrapper):
    """See the module docstring. Wrap the outermost env (outside ``TimeLimit``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._ended = True
        self._last_obs: Any = None
        self._success = False
        self._steps = 0
        self._frames: list[np.ndarray] = []
        self._video_path: Path | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = dict(options or {})
        video = options.pop("video_path", None)
        self._frames = []
        self._video_path = Path(video) if video else None
        self._steps = 0
        try:
            obs, info = self.env.reset(seed=seed, options=options or None)
        except Exception as err:  # recorded, not raised: the run goes on
            raise_interrupt(err)
            self._ended = True
            self._last_obs = placeholder_observation(self.observation_space)
            return self._last_obs, {"episode_end": True, "error": _describe(err)}
        self._ended = False
        self._last_obs = obs
        self._success = bool(info.get("is_success", False))
        self._capture()
        return obs, dict(info, episode_end=False, success_any=self._success)

    def step(self, action):
        if self._ended:
            return self._last_obs, 0.0, False, False, {"idle": True}
        try:
            obs, reward, terminated, truncated, info = self.env.step(action)
        except Exception as err:  # recorded, not raised: the run goes on
            raise_interrupt(err)
            self._ended = True
            self._flush_video()
            info = {"episode_end": True, "error": _describe(err), "steps": self._steps}
            return self._last_obs, 0.0, False, False, dict(info, success_any=self._success)
        self._steps += 1
        self._last_obs = obs
        self._success = self._success or bool(info.get("is_success", False))
        self._capture()
        ended = bool(terminated or truncated)
        info = dict(
            info,
            episode_end=ended,
            terminated=bool(terminated),
            truncated=bool(truncated),
            success_any=self._success,
            steps=self._steps,
        )
        if ended:
            self._ended = True
            self._flush_video()
        return obs, float(reward), False, False, info

    def _capture(self) -> None:
        if self._video_path is None:
            return
        # An env whose one step plays a whole motion (a grasp: approach, close, lift, hold)
        # keeps the frames of that motion; other envs are filmed one frame per step.
        frames = getattr(self.env.unwrapped, "execution_frames", None)
        if frames:
            self._frames.extend(np.asarray(f, dtype=np.uint8) for f in frames)
            return
        frame = self.env.render()
        if frame is not None:
            self._frames.append(np.asarray(frame, dtype=np.uint8))

    def _flush_video(self) -> None:
        if self._video_path is None or not self._frames:
            return
        import imageio.v2 as imageio

        fps = self.env.metadata.get("render_fps", 20)
        self._video_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self._video_path.with_name(self._video_path.stem + ".partial.mp4")
        imageio.mimsave(tmp, self._frames, fps=fps, macro_block_size=1)
        tmp.replace(self._video_path)
        self._frames = []


def placeholder_observation(space: gym.Space) -> Any:
    """A valid observation of ``space`` carrying no information (zeros, clipped to the
    bounds), returned for an episode whose ``reset`` failed; works for every space type."""
    if isinstance(space, gym.spaces.Box):
        return np.clip(np.zeros(space.shape, space.dtype), space.low, space.high).astype(
            space.dtype
        )
    if isinstance(space, gym.spaces.Dict):
        return {key: placeholder_observation(sub) for key, sub in space.spaces.items()}
    if isinstance(space, gym.spaces.Tuple):
        return tuple(placeholder_observation(sub) for sub in space.spaces)
    if isinstance(space, gym.spaces.Discrete):
        return np.int64(space.start)
    if isinstance(space, gym.spaces.MultiDiscrete):
        return np.zeros(space.shape, space.dtype) + space.start
    if isinstance(space, gym.spaces.MultiBinary):
        return np.zeros(space.shape, space.dtype)
    if isinstance(space, gym.spaces.Text):
        return space.character_list[0] * space.min_length if space.min_length else ""
    raise TypeError(f"no placeholder observation for {type(space).__name__}")


def _describe(err: BaseException) -> str:
    last = traceback.extract_tb(err.__traceback__)[-1:] if err.__traceback__ else []
    where = f" at {last[0].filename}:{last[0].lineno}" if last else ""
    return f"{type(err).__name__}: {err}{where}"
