"""Action-chunk training windows over a low-dimensional LeRobot dataset held in memory.

``LeRobotDataset`` with ``delta_timestamps`` builds each training sample by querying its table
frame by frame (about 11 ms per sample here, 0.7 s per batch of 64 — slower than the model's
own step on a CPU). For low-dimensional datasets the whole table fits in memory, so
:class:`InMemoryChunks` reads the columns once and cuts windows by index arithmetic, with the
same semantics as LeRobot's ``delta_timestamps``: ``n_obs_steps`` observations ending at the
current frame, ``horizon`` actions starting at the first of them, indices past an episode's
edges clamped to its first/last frame and flagged in ``<key>_is_pad``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch


class InMemoryChunks:
    """Windows of every frame of the (already filtered) ``dataset``.

    Args:
        dataset: a ``LeRobotDataset`` (its ``hf_dataset`` table is read once).
        observation_keys: low-dimensional observation columns to window.
        n_obs_steps: observations per sample.
        horizon: actions per sample.
    """

    def __init__(
        self, dataset, observation_keys: Sequence[str], n_obs_steps: int, horizon: int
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
        out["action"] = self.columns["action"][act_index]
        out["action_is_pad"] = act_pad
        return out
