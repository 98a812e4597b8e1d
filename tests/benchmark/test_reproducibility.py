"""Every episode's record follows from its scene, method and repeat: the same plan gives
byte-identical records (timing fields aside) with one or two processes and workers, after a kill
and a resume, and when one episode is replayed alone (``kdpe-gym replay``), in the toy,
grasping and retrieval families."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from kdpe_gym.benchmark import BenchConfig, CheckpointSpec, ResultStore, run_benchmark
from kdpe_gym.benchmark.plan import plan_episodes
from kdpe_gym.benchmark.replay import first_difference, replay_episode
from kdpe_gym.benchmark.runner import run_group, set_torch_threads
from kdpe_gym.benchmark.store import TIMING_FIELDS, without_timing
from kdpe_gym.cli import main
from tests.benchmark.test_benchmark import _toy_config as toy_config
from tests.retrieval.test_methods import SIZE, embedder_spec, tiny_dataset  # noqa: F401

GRASP = "kdpe_gym/GraspPartialView-v0"
RETRIEVAL = "kdpe_gym/PersonalizedRetrieval-v0"


def _toy_config(**overrides) -> BenchConfig:
    return toy_config(**{"episodes": 3, **overrides})


def _grasp_config(**overrides) -> BenchConfig:
    values = dict(
        tasks=(GRASP,),
        checkpoints=(CheckpointSpec(task=GRASP, quality="-", path=""),),
        methods=("partial", "oracle"),
        episodes=3,
        videos=0,
        threads=1,
    )
    values.update(overrides)
    return BenchConfig(**values)


def _run(config: BenchConfig, out: Path, **kwargs) -> list[dict]:
    store = ResultStore.open(out, config)
    run_benchmark(config, store, progress=False, **kwargs)
    return store.records()


def _canonical(records: list[dict]) -> list[str]:
    """Each record without its timing fields as the JSON text the store writes, sorted."""
    return sorted(json.dumps(without_timing(r), sort_keys=True) for r in records)


def _assert_reproducible(config: BenchConfig, tmp_path: Path, replay: list[dict]) -> list[dict]:
    """Run ``config`` (a) with one process and one worker, (b) with two of each, (c) killed
    after a few episodes of the middle of the plan (a torn line left behind) and resumed,
    and (d) replay the episodes ``replay`` names alone; every record must agree byte for byte
    apart from the timing fields. Returns the reference records."""
    reference = _run(config, tmp_path / "p1w1")
    assert len(reference) == len(plan_episodes(config))
    assert all(r["error"] is None for r in reference)

    wide = _run(config, tmp_path / "p2w2", processes=2, workers=2)
    assert _canonical(wide) == _canonical(reference)

    out = tmp_path / "killed"
    store = ResultStore.open(out, config)
    set_torch_threads(config.threads)
    run_group(plan_episodes(config)[1:3], config, 1, out, store.append)
    with open(store.path, "a", encoding="utf-8") as f:
        f.write(json.dumps(reference[0])[:50])  # the process died mid-write
    store = ResultStore.open(out, config, resume=True)
    assert run_benchmark(config, store, progress=False) == len(reference) - 2
    assert _canonical(store.records()) == _canonical(reference)

    for query in replay:
        result = replay_episode(tmp_path / "p1w1", **query)
        assert result.identical, result.message
        assert json.dumps(without_timing(result.replayed), sort_keys=True) == json.dumps(
            without_timing(result.stored), sort_keys=True
        )
    return reference


# ---- the toy family: the replay command end to end ------------------------------------------


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory) -> Path:
    config = _toy_config()
    out = tmp_path_factory.mktemp("toy-run")
    _run(config, out)
    return out


def test_replay_of_a_recorded_episode_is_identical(toy_run, capsys):
    argv = ["replay", str(toy_run), "--episode", "2", "--method", "toy-noisy", "--repeat", "1"]
    assert main(argv) == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("toy-noisy repeat 1 episode 2") and out.endswith(": identical")
    assert "env seed 100002" in out


def test_replay_names_the_first_field_that_differs(toy_run, tmp_path, capsys):
    import shutil

    run_dir = tmp_path / "edited"
    shutil.copytree(toy_run, run_dir)
    store = ResultStore(run_dir)
    records = store.records()
    target = next(r for r in records if (r["method"], r["episode"]) == ("toy-hint", 1))
    target["abs_error"] += 1e-12  # one bit off, as a different machine might give
    target["wall_time"] = 1e6  # timing fields are never compared
    store.path.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in records))
    assert main(["replay", str(run_dir), "--episode", "1", "--method", "toy-hint"]) == 1
    out = capsys.readouterr().out
    assert "abs_error: stored" in out and "wall_time" not in out and "identical" not in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--episode", "0", "--method", "toy-hint"], "holds no benchmark run"),
        (["--episode", "7", "--method", "toy-hint"], "no episode 7"),
        (["--episode", "0"], "narrow it with --method"),
        (["--episode", "0", "--method", "toy-noisy", "--repeat", "5"], "no episode 0"),
        (["--episode", "2", "--method", "toy-noisy", "--repeat", "1"], "not recorded"),
    ],
)
def test_replay_bad_input_is_one_line_and_exit_2(toy_run, tmp_path, capsys, args, message):
    import shutil

    run_dir = tmp_path / "run"
    if message == "holds no benchmark run":
        run_dir.mkdir()
    else:
        shutil.copytree(toy_run, run_dir)
        store = ResultStore(run_dir)
        kept = [
            r
            for r in store.records()
            if (r["method"], r["repeat"], r["episode"]) != ("toy-noisy", 1, 2)
        ]
        store.path.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in kept))
    assert main(["replay", str(run_dir), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("kdpe-gym replay: error:") and message in err and "\n" not in err
    assert main(["replay", str(tmp_path / "absent"), "--episode", "0"]) == 2
    assert "holds no benchmark run" in capsys.readouterr().err


def test_first_difference_reports_the_decision_where_choices_part():
    stored = {"choices": [3, 1, 4, 1], "steps": 32, "success": True, "wall_time": 1.0}
    assert first_difference(stored, {**stored, "wall_time": 2.0}) is None
    parted = {"choices": [3, 1, 0, 2, 2], "steps": 40, "success": False, "wall_time": 1.0}
    message = first_difference(stored, parted)
    assert message is not None
    assert message.startswith("choices parts at decision 2: stored 4, replayed 0")
    assert "3 fields differ: choices, steps, success" in message
    prefix = first_difference(stored, {**stored, "choices": [3, 1, 4, 1, 5]})
    assert prefix is not None and "decision 4: stored (ended), replayed 5" in prefix
    assert first_difference({"mAP": float("nan")}, {"mAP": float("nan")}) is None
    assert first_difference({"x": 0.75}, {"x": 0.25 * 3}) is None  # the same double
    one_ulp = first_difference({"x": 0.1}, {"x": math.nextafter(0.1, 1.0)})
    assert one_ulp == "x: stored 0.1, replayed 0.10000000000000002"  # floats bit for bit


def test_first_difference_names_the_earliest_per_decision_field_that_parts():
    stored = {
        "choices": [3, 1, 4, 1],
        "observation_digests": ["a", "b", "c", "d"],
        "population_digests": ["p", "q", "r", "s"],
    }
    # the inputs agree, the population parts at decision 1, the choice only at 2
    model = {**stored, "population_digests": ["p", "Q", "R", "S"], "choices": [3, 1, 0, 0]}
    assert first_difference(stored, model).startswith("population_digests parts at decision 1")
    # the inputs part first (the env or the renderer): named before the population
    inputs = {**model, "observation_digests": ["a", "B", "C", "D"]}
    assert first_difference(stored, inputs).startswith("observation_digests parts at decision 1")


def test_records_carry_a_digest_of_each_decisions_inputs_and_population():
    """Bit-level digests, so a replay can say whether inputs or the model parted first."""
    from kdpe_gym.manipulation.wrappers.policies import bytes_digest

    a = np.arange(6, dtype=np.float32).reshape(2, 3)
    assert bytes_digest(a) == bytes_digest(a.copy()) and len(bytes_digest(a)) == 16
    nudged = a.copy()
    nudged[1, 2] = np.nextafter(nudged[1, 2], np.float32(10))
    assert bytes_digest(nudged) != bytes_digest(a)  # one ulp
    assert bytes_digest(a) != bytes_digest(a.reshape(3, 2))  # the shape counts
    assert bytes_digest(torch.from_numpy(a)) == bytes_digest(a)


def test_toy_family_is_reproducible_in_every_executor(tmp_path):
    queries = [dict(episode=2, method="toy-noisy", repeat=1), dict(episode=0, method="toy-hint")]
    _assert_reproducible(_toy_config(episodes=4), tmp_path, queries)


# ---- grasping: the planner on the partial view, and the privileged oracle --------------------


def test_grasping_is_reproducible_in_every_executor(tmp_path):
    queries = [dict(episode=2, method="partial"), dict(episode=1, method="oracle")]
    reference = _assert_reproducible(_grasp_config(), tmp_path, queries)
    assert all(r["planned"] == 1 and r["plan_time"] > 0 for r in reference)
    assert "plan_time" in TIMING_FIELDS


def test_a_grasping_scene_run_alone_gives_the_record_it_had_in_the_larger_run(tmp_path):
    config = _grasp_config(methods=("partial",))
    inside = [r for r in _run(config, tmp_path / "wide") if r["env_seed"] == 100_002]
    alone = _run(dataclasses.replace(config, base_seed=100_002, episodes=1), tmp_path / "one")
    assert len(inside) == len(alone) == 1 and inside[0]["episode"] == 2
    assert _canonical([{**alone[0], "episode": 2}]) == _canonical(inside)


# ---- retrieval: a tiny synthetic dataset and embedder ---------------------------------------


def test_retrieval_is_reproducible_in_every_executor(tiny_dataset, embedder_spec, tmp_path):  # noqa: F811
    kwargs = {"root": str(tiny_dataset), "image_size": SIZE}
    config = BenchConfig(
        tasks=(RETRIEVAL,),
        checkpoints=(
            CheckpointSpec(
                task=RETRIEVAL, quality="1", path=embedder_spec, env_kwargs={"shots": 1}
            ),
        ),
        methods=("image", "token"),
        episodes=3,
        videos=0,
        threads=1,
        env_kwargs=kwargs,
        options={"token_steps": 5},
    )
    queries = [dict(episode=1, method="token"), dict(episode=2, method="image")]
    reference = _assert_reproducible(config, tmp_path, queries)
    # every episode answered its queries (one record per scene and method)
    maps = {r["env_seed"]: r["mAP"] for r in reference if r["method"] == "image"}
    assert len(maps) == 3 and all(0.0 <= m <= 1.0 for m in maps.values())
    assert {"pool_embedding_s", "prepare_s"} <= set(reference[0]) & set(TIMING_FIELDS)
