"""Action-chunk training windows over a LeRobot dataset held in memory.

``LeRobotDataset`` with ``delta_timestamps`` builds each training sample by querying its table
frame by frame (about 11 ms per sample here, 0.7 s per batch of 64 — slower than the model's
own step on a CPU), and for camera datasets decodes each sample's frames from video again
(0.75 s per batch of 64 on one core). The table of a kdpe-gym dataset fits in memory, and so do
its 84×84 camera frames as ``uint8`` (100 Lift demos: about 200 MB), so :class:`InMemoryChunks`
reads the columns and decodes every video once, through LeRobot's own decoder, then cuts
windows by index arithmetic, with the same semantics as LeRobot's ``delta_timestamps``:
``n_obs_steps`` observations ending at the current frame, ``horizon`` actions starting at the
first of them, indices past an episode's edges clamped to its first/last frame and flagged in
``<key>_is_pad``. Camera frames come out as LeRobot's do: float32 in [0, 1], channels first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import torch

MAX_IMAGE_BYTES = 4 * 1024**3
"""Decoded camera frames above this size stay on LeRobot's per-sample video path."""


def image_bytes(dataset, image_keys: Sequence[str]) -> int:
    """Bytes that ``dataset``'s frames of ``image_keys`` take decoded as ``uint8``."""
    return sum(math.prod(dataset.meta.features[key]["shape"]) for key in image_keys) * len(dataset)


def _decode_episode(dataset, episode: int, key: str, timestamps: torch.Tensor) -> torch.Tensor:
    """``episode``'s frames of camera ``key`` at ``timestamps`` as (T, C, H, W) ``uint8``,
    decoded by LeRobot's video reader with the dataset's backend and tolerance."""
    from lerobot.datasets.video_utils import decode_video_frames

    meta = dataset.meta
    start = float(meta.episodes[episode][f"videos/{key}/from_timestamp"])
    path = Path(dataset.root) / meta.get_video_file_path(episode, key)
    frames = decode_video_frames(
        path,
        [start + float(t) for t in timestamps],
        dataset.tolerance_s,
        getattr(dataset, "_video_backend", None) or "pyav",
        return_uint8=True,
    )
    return frames.reshape(len(timestamps), *frames.shape[-3:])


class InMemoryChunks:
    """Windows of every frame of the (already filtered) ``dataset``.

    Args:
        dataset: a ``LeRobotDataset`` (its ``hf_dataset`` table is read once).
        observation_keys: low-dimensional observation columns to window.
        n_obs_steps: observations per sample.
        horizon: actions per sample.
        image_keys: camera features to decode once and window like the observations.
    """

    def __init__(
        self,
        dataset,
        observation_keys: Sequence[str],
        n_obs_steps: int,
        horizon: int,
        image_keys: Sequence[str] = (),
    ) -> None:
        table = dataset.hf_dataset.with_format("torch")[:]
        episode = table["episode_index"].long()
        keep = torch.ones_like(episode, dtype=torch.bool)
        if getattr(dataset, "episodes", None) is not None:
            keep = torch.isin(episode, torch.as_tensor(list(dataset.episodes)))
        order = torch.argsort(table["index"].long()[keep])
        episode = episode[keep][order]
        self.keys = list(observation_keys)
        self.columns = {
            k: table[k][keep][order].float() for k in [*self.keys, "action"] if k in table
        }
        missing = [k for k in [*self.keys, "action"] if k not in self.columns]
        if missing:
            raise KeyError(f"the dataset has no column {missing}; it has {sorted(table)}")
        n = episode.shape[0]
        if n == 0:
            raise ValueError("the dataset holds no frames after filtering; check --filter")
        new_episode = torch.ones(n, dtype=torch.bool)
        new_episode[1:] = episode[1:] != episode[:-1]
        starts = torch.nonzero(new_episode).squeeze(1)
        ends = torch.cat([starts[1:] - 1, torch.tensor([n - 1])])
        lengths = ends - starts + 1
        self.first = torch.repeat_interleave(starts, lengths)
        self.last = torch.repeat_interleave(ends, lengths)
        self.image_keys = list(image_keys)
        self.images = {}
        if self.image_keys:
            timestamps = table["timestamp"][keep][order]
            episodes = episode[starts].tolist()
            for key in self.image_keys:
                self.images[key] = torch.cat(
                    [
                        _decode_episode(dataset, e, key, timestamps[s : t + 1])
                        for e, s, t in zip(episodes, starts.tolist(), ends.tolist(), strict=True)
                    ]
                )
        self.obs_offsets = torch.arange(1 - n_obs_steps, 1)
        self.action_offsets = torch.arange(1 - n_obs_steps, 1 - n_obs_steps + horizon)

    def __len__(self) -> int:
        return int(self.first.shape[0])

    def _window(self, rows: torch.Tensor, offsets: torch.Tensor):
        index = rows[:, None] + offsets[None, :]
        lo, hi = self.first[rows][:, None], self.last[rows][:, None]
        pad = (index < lo) | (index > hi)
        return torch.maximum(torch.minimum(index, hi), lo), pad

    def batch(self, rows: torch.Tensor) -> dict[str, torch.Tensor]:
        """Samples for frame indices ``rows``: (B, n_obs_steps, ...) observations, (B, horizon,
        D) actions and their ``*_is_pad`` flags."""
        rows = torch.as_tensor(rows, dtype=torch.long)
        obs_index, obs_pad = self._window(rows, self.obs_offsets)
        act_index, act_pad = self._window(rows, self.action_offsets)
        out = {k: self.columns[k][obs_index] for k in self.keys}
        out.update({f"{k}_is_pad": obs_pad for k in self.keys})
        for k in self.image_keys:
            out[k] = (self.images[k][obs_index] / 255.0).to(torch.float32)
            out[f"{k}_is_pad"] = obs_pad
        out["action"] = self.columns["action"][act_index]
        out["action_is_pad"] = act_pad
        return out
