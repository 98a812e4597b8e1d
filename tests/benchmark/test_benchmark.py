"""kdpe-gym bench: reproducible records, resume after a kill, executors agree, crashes recorded,
reports rebuilt from the store."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tests.benchmark.crashing_env
import tests.wrappers.toy_env  # noqa: F401  (registers the toy env)
from kdpe_gym.benchmark import BenchConfig, CheckpointSpec, ResultStore, run_benchmark
from kdpe_gym.benchmark.plan import plan_episodes
from kdpe_gym.benchmark.report import csv_table, markdown_table, wilson_interval, write_report
from kdpe_gym.benchmark.store import RunDirectoryError
from kdpe_gym.cli import main

TOY = "tests.wrappers.toy_env:KDPEToyReach-v0"
CRASHING = "tests.benchmark.crashing_env:KDPECrashingReach-v0"
ROOT = Path(__file__).resolve().parents[2]


def _config(checkpoint: Path, env_id: str = TOY, **overrides) -> BenchConfig:
    values = dict(
        tasks=(env_id,),
        checkpoints=(CheckpointSpec(task=env_id, quality="ph", path=str(checkpoint)),),
        episodes=3,
        repeats=2,
        population=4,
        videos=0,
        threads=1,
    )
    values.update(overrides)
    return BenchConfig(**values)


def _comparable(records: list[dict]) -> list[dict]:
    """Records without wall times, in a canonical order."""
    stripped = [{k: v for k, v in r.items() if k != "wall_time"} for r in records]
    return sorted(stripped, key=lambda r: json.dumps(r, sort_keys=True))


def _run(config: BenchConfig, out: Path, **kwargs) -> list[dict]:
    store = ResultStore.open(out, config)
    run_benchmark(config, store, progress=False, **kwargs)
    return store.records()


@pytest.fixture(scope="module")
def reference_run(tiny_checkpoint, tmp_path_factory):
    config = _config(tiny_checkpoint)
    out = tmp_path_factory.mktemp("reference")
    return config, out, _run(config, out)


def test_plan_shares_scenes_and_repeats_only_dp(tiny_checkpoint):
    config = _config(tiny_checkpoint)
    specs = plan_episodes(config)
    by_method: dict[str, set] = {}
    for s in specs:
        by_method.setdefault(s.method, set()).add((s.repeat, s.env_seed))
    assert by_method["dp"] == {(r, config.base_seed + i) for r in range(2) for i in range(3)}
    for method in ("kdpe", "tr-kdpe", "kdpe-ood"):
        assert by_method[method] == {(0, config.base_seed + i) for i in range(3)}
    dp_seeds = {s.selector_seed for s in specs if s.method == "dp"}
    assert len(dp_seeds) == 2


def test_records_cover_the_plan(reference_run):
    config, _, records = reference_run
    assert len(records) == len(plan_episodes(config)) == 3 * (2 + 1 + 1 + 1)
    for r in records:
        assert r["error"] is None
        assert 1 <= r["steps"] <= 24 and r["decisions"] >= 1
        assert isinstance(r["success"], bool) and r["wall_time"] > 0


def test_same_arguments_give_identical_records(reference_run, tmp_path):
    config, _, records = reference_run
    assert _comparable(_run(config, tmp_path / "again")) == _comparable(records)


def test_dp_repeats_choose_differently(reference_run):
    _, _, records = reference_run
    dp = {(r["repeat"], r["episode"]): r for r in records if r["method"] == "dp"}
    assert set(dp) == {(rep, ep) for rep in range(2) for ep in range(3)}
    assert len({r["selector_seed"] for r in dp.values()}) == 2
    # Same scenes and noise, different selector seeds: the uniform draws differ.
    assert any(dp[(0, i)]["choices"] != dp[(1, i)]["choices"] for i in range(3))
    for r in records:
        assert len(r["choices"]) == r["decisions"]
        assert all(0 <= c < 4 for c in r["choices"])


def test_more_workers_give_identical_records(reference_run, tmp_path):
    config, _, records = reference_run
    assert _comparable(_run(config, tmp_path / "w2", workers=2)) == _comparable(records)


def test_parallel_processes_give_identical_records(reference_run, tmp_path):
    config, _, records = reference_run
    out = tmp_path / "p2"
    assert _comparable(_run(config, out, processes=2)) == _comparable(records)
    # A resumed run with processes has nothing left to do and runs nothing twice.
    store = ResultStore.open(out, config, resume=True)
    assert run_benchmark(config, store, progress=False, processes=2) == 0
    assert len(store.records()) == len(records)


def test_kill_and_resume_gives_the_uninterrupted_records(reference_run, tmp_path):
    config, _, records = reference_run
    ckpt = config.checkpoints[0].path
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "kdpe_gym.cli",
        "bench",
        "--tasks",
        TOY,
        "--checkpoints",
        f"ph={ckpt}",
        "--episodes",
        "3",
        "--repeats",
        "2",
        "--population",
        "4",
        "--videos",
        "0",
        "--threads",
        "1",
        "--out",
        str(out),
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    records_file = out / "records.jsonl"
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None:
        if records_file.exists() and records_file.read_text().count("\n") >= 4:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = ResultStore(out).records()
    assert 4 <= len(partial) < len(records), "the kill should land mid-run"
    assert main([*cmd[3:], "--resume"]) == 0
    resumed = ResultStore(out).records()
    assert len(resumed) == len(
        {json.dumps(r["episode"]) + r["method"] + str(r["repeat"]) for r in resumed}
    )
    assert _comparable(resumed) == _comparable(records)
    assert _comparable(resumed[: len(partial)]) == _comparable(partial)  # nothing rewritten


@pytest.mark.slow
def test_ray_executor_agrees_with_local(reference_run, tmp_path):
    ray = pytest.importorskip("ray")
    config, _, records = reference_run
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}},
    )
    try:
        got = _run(config, tmp_path / "ray", executor="ray", shard_size=2)
    finally:
        ray.shutdown()
    assert _comparable(got) == _comparable(records)


def test_crashing_env_is_recorded_and_the_run_goes_on(tiny_checkpoint, tmp_path):
    config = _config(tiny_checkpoint, env_id=CRASHING, methods=("kdpe",), episodes=4, base_seed=10)
    records = _run(config, tmp_path / "crash", workers=2)
    assert len(records) == 4
    by_seed = {r["env_seed"]: r for r in records}
    for seed in (11, 13):
        assert "simulated physics failure" in by_seed[seed]["error"]
        assert by_seed[seed]["success"] is False
    for seed in (10, 12):
        assert by_seed[seed]["error"] is None
    row = csv_table(records).strip().splitlines()[1].split(",")
    assert row[0] == "kdpe" and row[-1] == "2"  # the CSV counts the crashed episodes


def test_report_rebuilds_from_records(reference_run, capsys):
    config, out, records = reference_run
    first = write_report(out)
    csv_first = (out / "results.csv").read_text()
    assert main(["report", str(out)]) == 0
    assert capsys.readouterr().out.strip() == first.strip()
    assert (out / "results.csv").read_text() == csv_first == csv_table(records)
    assert (out / "success.png").stat().st_size > 1000
    assert "| DP |" in first and "| KDPE |" in first and "Tr-KDPE" in first
    assert f"population N: {config.population}" in first


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(100, 100)[1] == 1.0


def test_table_layout_mean_std_over_repeats():
    def rec(method, repeat, success, quality="ph"):
        return {
            "task": "Lift",
            "quality": quality,
            "method": method,
            "repeat": repeat,
            "success": success,
            "error": None,
        }

    records = [
        rec("dp", 0, True),
        rec("dp", 0, True),
        rec("dp", 1, True),
        rec("dp", 1, False),
        rec("kdpe", 0, True),
        rec("kdpe", 0, False),
        rec("kdpe", 0, True, "mh"),
        rec("kdpe", 0, True, "mh"),
    ]
    table = markdown_table(records)
    assert "| Method | Lift ph | Lift mh | Avg |" in table
    assert "| DP | 75.0 ± 25.0 [" in table
    assert "| KDPE | 50.0 [" in table and "| 75.0 |" in table
    # A colour-shift run's records get their own columns beside the standard ones.
    shifted = [dict(r, variant="colorshift") for r in records[:2]]
    table = markdown_table([dict(r, variant="standard") for r in records] + shifted)
    assert "| Method | Lift ph | Lift mh | Lift ph colorshift | Avg |" in table


def test_store_refuses_reuse_and_changed_settings(tiny_checkpoint, tmp_path):
    config = _config(tiny_checkpoint)
    ResultStore.open(tmp_path / "run", config)
    with pytest.raises(RunDirectoryError, match="--resume"):
        ResultStore.open(tmp_path / "run", config)
    changed = _config(tiny_checkpoint, population=8)
    with pytest.raises(RunDirectoryError, match="population"):
        ResultStore.open(tmp_path / "run", changed, resume=True)
    store = ResultStore.open(tmp_path / "run", config, resume=True)
    store.append({"a": 1})
    with open(store.path, "a") as f:
        f.write('{"torn": ')
    assert ResultStore.open(tmp_path / "run", config, resume=True).records() == [{"a": 1}]
    assert ResultStore.open(tmp_path / "run", config, overwrite=True).records() == []


def test_bad_arguments_name_the_problem(tiny_checkpoint):
    with pytest.raises(ValueError, match="unknown methods"):
        _config(tiny_checkpoint, methods=("best",))
    with pytest.raises(ValueError, match="ddim:10"):
        main(
            [
                "bench",
                "--tasks",
                "Lift",
                "--checkpoints",
                "ph=x",
                "--sampler",
                "euler",
                "--out",
                "/tmp/never",
            ]
        )


def test_local_order_interleaves_methods_so_partial_runs_stay_balanced(tiny_checkpoint):
    from kdpe_gym.benchmark.executors import interleaved_chunks

    config = _config(tiny_checkpoint, episodes=10, repeats=2)
    chunks = interleaved_chunks(plan_episodes(config), 5)
    assert all(len({s.group for s in c}) == 1 and len(c) == 5 for c in chunks)
    first_round = [(c[0].method, c[0].repeat) for c in chunks[:5]]
    assert first_round == [("dp", 0), ("dp", 1), ("kdpe", 0), ("tr-kdpe", 0), ("kdpe-ood", 0)]
    assert [s.episode for s in chunks[5]] == [5, 6, 7, 8, 9]
    assert sorted(s.key for c in chunks for s in c) == sorted(s.key for s in plan_episodes(config))
