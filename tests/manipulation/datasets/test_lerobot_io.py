"""LeRobot writer/reader: round trips, episode metadata and filters, action chunks, errors."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from kdpe_gym.contracts.features import ACTION
from kdpe_gym.manipulation.datasets.lerobot_io import (
    DatasetError,
    Episode,
    EpisodeInfo,
    action_chunk_timestamps,
    available_filters,
    is_complete,
    load_episodes,
    open_dataset,
    write_dataset,
)

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def synthetic_episode(
    seed: int, length: int, info: EpisodeInfo, *, cameras: tuple[str, ...] = ()
) -> Episode:
    """A random episode with the right shapes (the values only need to round-trip)."""
    rng = np.random.default_rng(seed)
    return Episode(
        task="lift the cube",
        state=rng.normal(size=(length, 9)).astype(np.float32),
        environment_state=rng.normal(size=(length, 4)).astype(np.float32),
        action=rng.normal(size=(length, 10)).astype(np.float32),
        reward=(np.arange(length) == length - 1).astype(np.float32),
        done=(np.arange(length) == length - 1),
        info=info,
        images={
            cam: np.full((length, 84, 84, 3), 40 * (i + 1), dtype=np.uint8)
            for i, cam in enumerate(cameras)
        },
        sim_state=rng.normal(size=(length, 5)),
    )


INFOS = [
    EpisodeInfo("mh", "mh_better_1", "better", seed=0, filters=("train",)),
    EpisodeInfo("mh", "mh_worse_1", "worse", seed=1, filters=("train",)),
    EpisodeInfo("mh", "mh_worse_2", "worse", seed=2, filters=("valid",)),
]


@pytest.fixture(scope="module")
def lowdim_dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Episode]]:
    root = tmp_path_factory.mktemp("ds") / "lift_mh"
    episodes = [synthetic_episode(i, 12 + 3 * i, info) for i, info in enumerate(INFOS)]
    write_dataset(episodes, root, repo_id="local/lift_mh")
    return root, episodes


def test_round_trip_frames_and_actions(lowdim_dataset: tuple[Path, list[Episode]]) -> None:
    root, episodes = lowdim_dataset
    assert is_complete(root)
    loaded = load_episodes(root)
    assert len(loaded) == len(episodes)
    for got, want in zip(loaded, episodes, strict=True):
        np.testing.assert_array_equal(got.action, want.action)
        np.testing.assert_array_equal(got.state, want.state)
        np.testing.assert_array_equal(got.environment_state, want.environment_state)
        np.testing.assert_array_equal(got.reward, want.reward)
        np.testing.assert_array_equal(got.done, want.done)
        np.testing.assert_array_equal(got.sim_state, want.sim_state)
        assert got.info == want.info
        assert got.task == want.task


def test_lerobot_class_reads_frames(lowdim_dataset: tuple[Path, list[Episode]]) -> None:
    root, episodes = lowdim_dataset
    ds = open_dataset(root)
    assert ds.num_episodes == 3
    assert ds.fps == 20
    assert ds.features[ACTION]["names"][3] == "rot6d_r0c0"
    item = ds[len(episodes[0]) + 2]  # third frame of the second episode
    np.testing.assert_allclose(item[ACTION].numpy(), episodes[1].action[2])
    assert item["task"] == "lift the cube"


def test_episode_filters_by_tier_and_mask(lowdim_dataset: tuple[Path, list[Episode]]) -> None:
    root, _ = lowdim_dataset
    assert set(available_filters(root)) >= {"mh", "better", "worse", "train", "valid"}
    worse = open_dataset(root, filters="worse")
    assert worse.num_episodes == 2
    assert worse.episodes == [1, 2]
    assert open_dataset(root, filters=["worse", "train"]).episodes == [1]
    # LeRobot alone, without this package's helper: the columns are in its episode table.
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    plain = LeRobotDataset(
        "local/lift_mh", root=root, episode_filter=lambda ep: ep["operator"] == "mh_better_1"
    )
    assert plain.episodes == [0]
    with pytest.raises(DatasetError, match=r"unknown episode filter.*'expert'"):
        open_dataset(root, filters="expert")


def test_action_chunks_have_padding_masks(lowdim_dataset: tuple[Path, list[Episode]]) -> None:
    root, episodes = lowdim_dataset
    ds = open_dataset(root, delta_timestamps=action_chunk_timestamps(horizon=16, n_obs_steps=2))
    n0 = len(episodes[0])
    last = ds[n0 - 1]  # last frame of the first episode
    assert last[ACTION].shape == (16, 10)
    pad = last["action_is_pad"].numpy()
    assert not pad[:2].any() and pad[2:].all()
    first = ds[0]
    assert first["observation.state_is_pad"].tolist() == [True, False]
    # Episode 0 has 12 frames: chunk step 0 is padding before the start, steps 1..12 are the
    # episode, steps 13..15 pad past its end.
    np.testing.assert_allclose(first[ACTION][1:13].numpy(), episodes[0].action)
    assert first["action_is_pad"].tolist() == [True] + [False] * 12 + [True] * 3


def test_video_cameras_round_trip(tmp_path: Path) -> None:
    info = EpisodeInfo("ph", "ph_0", "proficient", seed=3)
    episode = synthetic_episode(0, 6, info, cameras=("agentview", "robot0_eye_in_hand"))
    root = write_dataset([episode], tmp_path / "cams", repo_id="local/cams")
    ds = open_dataset(root)
    assert set(ds.meta.video_keys) == {
        "observation.images.agentview",
        "observation.images.robot0_eye_in_hand",
    }
    (loaded,) = load_episodes(root)
    for cam, frames in episode.images.items():
        assert np.abs(loaded.images[cam].astype(int) - frames.astype(int)).max() <= 3


def test_wrong_action_dimension_leaves_nothing(tmp_path: Path) -> None:
    info = EpisodeInfo("ph", "ph_0", "proficient")
    good = synthetic_episode(0, 5, info)
    bad = synthetic_episode(1, 5, info)
    bad.action = bad.action[:, :7]
    root = tmp_path / "bad"
    with pytest.raises(DatasetError, match=r"episode 1 .*action has shape \(5, 7\).*10-D"):
        write_dataset([good, bad], root, repo_id="local/bad")
    assert not is_complete(root)
    assert sorted(p.name for p in root.iterdir()) == []
    with pytest.raises(DatasetError, match="not a complete kdpe-gym dataset"):
        open_dataset(root)


def test_refuses_existing_dataset(lowdim_dataset: tuple[Path, list[Episode]]) -> None:
    root, episodes = lowdim_dataset
    with pytest.raises(FileExistsError, match="already holds dataset folders"):
        write_dataset(episodes, root, repo_id="local/lift_mh")
    assert is_complete(root)
