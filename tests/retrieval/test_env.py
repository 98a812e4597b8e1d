"""``kdpe_gym/PersonalizedRetrieval-v0`` on a tiny synthetic dataset: contract, seeding, metrics."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.datasets import ImagePool
from kdpe_gym.retrieval.env import QUERY_CHARSET, decode_text
from kdpe_gym.retrieval.report import RECORD_INFO_KEYS, report_markdown, report_plots
from kdpe_gym.retrieval.synthetic import SyntheticConfig, generate_dataset

ENV_ID = "kdpe_gym/PersonalizedRetrieval-v0"
TINY = SyntheticConfig(
    seed=5,
    concepts=3,
    chimeras=1,
    images_per_query=2,
    support_images=3,
    image_size=32,
    pairs_per_context=1,
    triples_per_context=1,
    negative_images=2,
    contexts_per_kind=1,
    training_pairs=0,
)


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate_dataset(tmp_path_factory.mktemp("retrieval_env") / "ds", TINY, progress=False)


def _make(root: Path, **kwargs: object) -> gym.Env:
    kwargs = {"shots": 2, "image_size": 24, **kwargs}
    return gym.make(ENV_ID, root=str(root), **kwargs)


def _run(env: gym.Env, policy) -> tuple[list[float], dict]:
    env.reset(seed=0)
    rewards, truncated = [], False
    while not truncated:
        _, reward, terminated, truncated, info = env.step(policy(env))
        assert not terminated
        rewards.append(reward)
    return rewards, info


def _oracle(env: gym.Env) -> np.ndarray:
    scores = np.zeros(len(env.unwrapped.pool_files), np.float32)
    scores[list(env.unwrapped.current_ground_truth())] = 1.0
    return scores


def test_checkers_pass(root: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(_make(root).unwrapped)
        # stable-baselines3 takes arrays only: the character-code form of the texts
        codes = _make(root, text_encoding="codes")
        check_env(codes.unwrapped)
        sb3_check_env(codes.unwrapped)
    obs, _ = codes.reset(seed=0)
    assert decode_text(obs["query"], codes.unwrapped.charset) == codes.unwrapped.current_query.text


def test_observation_and_info_contract(root: Path) -> None:
    env = _make(root)
    obs, info = env.reset(seed=1)
    space = env.observation_space
    assert isinstance(space["query"], gym.spaces.Text)
    assert set(QUERY_CHARSET) <= set(space["query"].character_set)
    assert space["support_images"].shape == (3, 2, 24, 24, 3)
    assert obs["support_images"].dtype == np.uint8 and obs["support_images"].any()
    query = env.unwrapped.current_query
    assert obs["query"] == query.text and "*" in obs["query"]
    ids = obs["concept_ids"]
    assert list(ids[: len(query.concept_ids)]) == list(query.concept_ids)
    assert (ids[len(query.concept_ids) :] == -1).all()
    assert obs["kind"] == ",".join(query.kinds)
    pool = info["pool"]
    assert isinstance(pool, ImagePool) and len(pool) == info["pool_size"]
    assert pool.files == env.unwrapped.pool_files
    assert env.action_space.shape == (len(pool),)
    assert pool[0].shape == (32, 32, 3)
    assert [len(files) for files in info["support_files"]] == [2, 2, 2]
    assert info["num_queries"] == len(env.unwrapped.dataset.queries)
    assert {c.name for c in info["concepts"]} == {c.name for c in env.unwrapped.dataset.concepts}
    _, second = env.reset(seed=2)
    assert second["pool"] is pool  # one object: embed it once


def test_oracle_scores_perfectly_and_reward_is_ap(root: Path) -> None:
    env = _make(root)
    rewards, info = _run(env, _oracle)
    assert rewards == [1.0] * len(rewards)
    assert info["mAP"] == 1.0 and info["mRR"] == 1.0 and info["R@1"] == 1.0
    assert info["queries"] == len(rewards)
    for key in RECORD_INFO_KEYS:
        assert key in info
        assert isinstance(info[key], (int, float, str))
    assert set(json.loads(info["mAP_by_kind"])) == set(env.unwrapped.dataset.kinds)
    # a perfect ranking recognises every concept and context of the single-concept queries
    assert info["F1_concepts"] == 1.0 and info["F1_contexts"] == 1.0
    assert json.loads(info["AP_per_query"]) == [1.0] * len(rewards)
    groups = json.loads(info["query_groups"])
    assert groups["all"] == list(range(len(rewards)))
    assert set(groups) == {"all", "context-heavy", "recontextualization", "action", "interaction"}
    with pytest.raises(RuntimeError, match="reset"):
        env.step(_oracle(env))


def test_constant_scores_rank_every_ground_truth_last(root: Path) -> None:
    env = _make(root)
    env.reset(seed=0)
    ground_truth = env.unwrapped.current_ground_truth()
    size = len(env.unwrapped.pool_files)
    _, reward, _, _, info = env.step(np.zeros(size, np.float32))
    last = range(size - len(ground_truth) + 1, size + 1)
    assert reward == pytest.approx(np.mean([(i + 1) / r for i, r in enumerate(last)]))
    assert info["RR"] == pytest.approx(1 / last[0])


def test_seeding(root: Path) -> None:
    env = _make(root, shots=1)
    first = env.reset(seed=7)[1]["support_files"]
    order = [env.unwrapped.current_query.row]
    again = env.reset(seed=7)[1]["support_files"]
    assert first == again and order == [env.unwrapped.current_query.row]
    orders = set()
    for seed in range(6):
        env.reset(seed=seed)
        orders.add(tuple(env.unwrapped._order))
    assert len(orders) > 1
    # k = 1 over the draws 0..2 uses each of a concept's 3 support images once
    draws = [env.reset(seed=0, options={"support_draw": j})[1]["support_files"] for j in range(3)]
    for concept_id, files in enumerate(env.unwrapped.dataset.support):
        assert sorted(d[concept_id][0] for d in draws) == sorted(files)


def test_max_queries_and_dataset_order(root: Path) -> None:
    env = _make(root, query_order="dataset")
    env.reset(seed=0, options={"max_queries": 2})
    assert env.unwrapped.current_query.row == env.unwrapped.dataset.queries[0].row
    _, _, _, truncated, _ = env.step(_oracle(env))
    assert not truncated
    _, _, _, truncated, info = env.step(_oracle(env))
    assert truncated and info["queries"] == 2


def test_bad_actions_and_arguments(root: Path) -> None:
    env = _make(root)
    env.reset(seed=0)
    size = len(env.unwrapped.pool_files)
    with pytest.raises(ValueError, match=rf"shape \({size},\)"):
        env.step(np.zeros(size + 1, np.float32))
    scores = np.zeros(size, np.float32)
    scores[3] = np.nan
    with pytest.raises(ValueError, match="score 3 is nan"):
        env.step(scores)
    with pytest.raises(InputError, match="shots"):
        _make(root, shots=4)
    with pytest.raises(InputError, match="query_order"):
        _make(root, query_order="random")
    with pytest.raises(InputError, match="unknown reset options"):
        env.reset(seed=0, options={"shots": 3})


def test_root_none_reads_the_default_folder(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("KDPE_GYM_RETRIEVAL_ROOT", str(root))
    env = gym.make(ENV_ID, shots=1, image_size=16)
    assert env.unwrapped.dataset.root == root


def test_report_from_episode_records(root: Path, tmp_path: Path) -> None:
    records = []
    for method, policy in (
        ("oracle", _oracle),
        ("constant", lambda e: np.zeros(len(e.unwrapped.pool_files), np.float32)),
    ):
        for episode in range(2):
            env = _make(root)
            _, info = _run(env, policy)
            record = {"method": method, "repeat": 0, "episode": episode, "env_seed": episode,
                      "env_id": ENV_ID, "column": "synthetic k=2", "error": None}  # fmt: skip
            record.update({key: info[key] for key in RECORD_INFO_KEYS})
            records.append(record)
    records.append({"method": "broken", "repeat": 0, "episode": 0, "env_seed": 0, "env_id": ENV_ID,
                    "column": "synthetic k=2", "error": "RuntimeError: boom"})  # fmt: skip
    text = report_markdown(records)
    assert "| synthetic k=2 | 0 | oracle | 100.00 ± 0.00 | 100.00 ± 0.00 |" in text
    assert "| synthetic k=2 | 0 | broken | error (1/1)" in text
    constant_map = 100 * records[2]["mAP"]
    assert f"| synthetic k=2 | 0 | constant | {constant_map:.2f} ± 0.00 |" in text
    for title in ("Table 7.2", "Table 7.7", "Table 7.3", "mAP breakdowns"):
        assert title in text
    assert not math.isnan(constant_map)
    paths = report_plots(records, tmp_path)
    assert [p.name for p in paths] == ["retrieval_map.png"] and paths[0].stat().st_size > 0
