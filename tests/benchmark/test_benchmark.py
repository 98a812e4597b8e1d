"""kdpe-gym bench: reproducible records, resume after a kill, executors agree, crashes recorded,
reports rebuilt from the store."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tests.benchmark.crashing_env
import tests.manipulation.wrappers.toy_env  # noqa: F401  (registers the toy env)
from kdpe_gym.benchmark import BenchConfig, CheckpointSpec, ResultStore, run_benchmark
from kdpe_gym.benchmark.plan import plan_episodes
from kdpe_gym.benchmark.report import write_report
from kdpe_gym.benchmark.store import RunDirectoryError, without_timing
from kdpe_gym.cli import main
from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.report import csv_table, markdown_table
from kdpe_gym.statistics import wilson_interval
from tests.refusals import refused

TOY = "tests.manipulation.wrappers.toy_env:KDPEToyReach-v0"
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
    """Records without their timing fields, in a canonical order."""
    stripped = [without_timing(r) for r in records]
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


@pytest.mark.parametrize("workers", [1, 2])
def test_parallel_processes_give_identical_records(reference_run, tmp_path, workers):
    config, _, records = reference_run
    out = tmp_path / "p2"
    got = _run(config, out, processes=2, workers=workers)
    assert _comparable(got) == _comparable(records)
    # A resumed run with processes has nothing left to do and runs nothing twice.
    store = ResultStore.open(out, config, resume=True)
    assert run_benchmark(config, store, progress=False, processes=2, workers=workers) == 0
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


def test_plan_seeds_follow_the_scene_not_the_base_seed(tiny_checkpoint):
    wide = plan_episodes(_config(tiny_checkpoint, base_seed=100_000, episodes=5))
    alone = plan_episodes(_config(tiny_checkpoint, base_seed=100_003, episodes=1))
    scene = [s for s in wide if s.env_seed == 100_003]
    assert len(scene) == len(alone) == 2 + 1 + 1 + 1  # dp twice, every other method once
    for inside, single in zip(scene, alone, strict=True):
        assert inside.episode == 3 and single.episode == 0
        assert dataclasses.replace(inside, episode=0) == single
    # the repeats of dp still draw differently, and methods do not share a selector seed
    assert len({s.selector_seed for s in alone}) == len(alone)


def test_a_scene_run_alone_gives_the_record_it_had_in_the_larger_run(reference_run, tmp_path):
    config, _, records = reference_run
    scene = config.base_seed + 2
    alone = _run(dataclasses.replace(config, base_seed=scene, episodes=1), tmp_path / "alone")
    inside = [r for r in records if r["env_seed"] == scene]
    assert len(alone) == len(inside) == 5
    assert {r["episode"] for r in alone} == {0} and {r["episode"] for r in inside} == {2}
    # apart from the timing fields and the scene's index in its run, nothing differs
    strip = lambda rs: _comparable([{**r, "episode": None} for r in rs])  # noqa: E731
    assert strip(alone) == strip(inside)


def test_replay_reproduces_a_dp_episode_and_names_the_decision_where_runs_part(
    reference_run, tmp_path, capsys
):
    import shutil

    _, out, _ = reference_run
    run_dir = tmp_path / "run"
    shutil.copytree(out, run_dir)
    argv = ["replay", str(run_dir), "--method", "dp", "--repeat", "1", "--episode", "2"]
    assert main(argv) == 0
    assert capsys.readouterr().out.strip().endswith("identical")
    assert main(["replay", str(run_dir), "--method", "tr-kdpe", "--episode", "0"]) == 0
    capsys.readouterr()

    store = ResultStore(run_dir)
    edited = store.records()
    target = next(r for r in edited if (r["method"], r["repeat"], r["episode"]) == ("dp", 1, 2))
    assert len(target["choices"]) >= 2
    target["choices"][1] = (target["choices"][1] + 1) % 4
    store.path.write_text("".join(json.dumps(r, sort_keys=True) + "\n" for r in edited))
    assert main(argv) == 1
    printed = capsys.readouterr().out
    assert "choices parts at decision 1" in printed and "identical" not in printed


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
    with pytest.raises(ValueError, match="unknown method 'best'"):
        _config(tiny_checkpoint, methods=("best",))
    with pytest.raises(ValueError, match="runs on grasping envs"):
        _config(tiny_checkpoint, methods=("oracle",))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--tasks", "Nope", "--checkpoints", "ph=x"], "unknown task 'Nope'"),
        (["--tasks", "Lift", "--checkpoints", "ph=x", "--sampler", "euler"], "ddim:10"),
        (["--tasks", "Lift", "--checkpoints", "Lift/ph=/nonexistent"], "/nonexistent"),
        (["--tasks", "Lift"], "--checkpoints"),
        (["--tasks", "Lift", "--checkpoints", "ph=x", "--methods", "best"], "unknown method"),
        (["--tasks", "Lift,GraspPartialView", "--checkpoints", "Lift/ph=x"], "mixes env families"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, message):
    err = refused(["bench", *argv, "--out", str(tmp_path / "run")], capsys)
    assert message in err
    assert not (tmp_path / "run" / "records.jsonl").exists()


def test_a_checkpoint_that_does_not_fit_its_env_is_refused_before_any_episode(
    tiny_checkpoint, tmp_path, capsys
):

    # lacks the checkpoint's object
    env_id = "tests.manipulation.wrappers.toy_env:KDPEToyReachNoObject-v0"
    argv = ["bench", "--tasks", env_id, "--checkpoints", f"ph={tiny_checkpoint}"]
    argv += ["--methods", "kdpe", "--episodes", "2", "--population", "4", "--videos", "0"]
    err = refused([*argv, "--out", str(tmp_path / "run")], capsys)
    assert "does not fit" in err and str(tiny_checkpoint) in err
    records = tmp_path / "run" / "records.jsonl"
    assert not records.exists() or not records.read_text().strip()


@pytest.mark.parametrize("n", range(1, 31))
def test_report_handles_all_success_and_all_failure_cells(n, tmp_path):
    from kdpe_gym.manipulation.report import bar_plot

    for success in (True, False):
        lo, hi = wilson_interval(n if success else 0, n)
        p = 1.0 if success else 0.0
        assert 0.0 <= lo <= p <= hi <= 1.0
        records = [
            {
                "task": "Lift",
                "quality": "ph",
                "method": "kdpe",
                "repeat": 0,
                "episode": i,
                "success": success,
                "error": None,
            }
            for i in range(n)
        ]
        assert f"| KDPE | {100 * p:.1f} [" in markdown_table(records)
        bar_plot(records, tmp_path / "bars.png")  # a negative error bar would raise
        assert (tmp_path / "bars.png").stat().st_size > 1000


def test_an_errored_cell_is_never_shown_as_a_success_rate():
    records = [
        {
            "task": "Can",
            "quality": "ph",
            "method": "kdpe",
            "repeat": 0,
            "episode": i,
            "success": False,
            "error": "LayoutMismatchError: ...",
        }
        for i in range(3)
    ]
    table = markdown_table(records)
    assert "error (3/3 episodes)" in table and "0.0" not in table


def test_local_order_interleaves_methods_so_partial_runs_stay_balanced(tiny_checkpoint):
    from kdpe_gym.benchmark.executors import interleaved_chunks

    config = _config(tiny_checkpoint, episodes=10, repeats=2)
    chunks = interleaved_chunks(plan_episodes(config), 5)
    assert all(len({s.group for s in c}) == 1 and len(c) == 5 for c in chunks)
    first_round = [(c[0].method, c[0].repeat) for c in chunks[:5]]
    assert first_round == [("dp", 0), ("dp", 1), ("kdpe", 0), ("tr-kdpe", 0), ("kdpe-ood", 0)]
    assert [s.episode for s in chunks[5]] == [5, 6, 7, 8, 9]
    assert sorted(s.key for c in chunks for s in c) == sorted(s.key for s in plan_episodes(config))


# ---- a second env family, and envs that fail in reset or return NaN --------------------------

TOY_GUESS = "tests.benchmark.toy_family:KDPEToyGuess-v0"


def _toy_config(**overrides) -> BenchConfig:
    values = dict(
        tasks=(TOY_GUESS,),
        checkpoints=(CheckpointSpec(task=TOY_GUESS, quality="-", path=""),),
        methods=("toy-hint", "toy-noisy"),
        episodes=6,
        repeats=2,
        videos=0,
        threads=1,
        plugins=("tests.benchmark.toy_family",),
    )
    values.update(overrides)
    return BenchConfig(**values)


@pytest.fixture(scope="module")
def toy_reference(tmp_path_factory):
    config = _toy_config()
    return config, _run(config, tmp_path_factory.mktemp("toy"))


def test_a_second_family_runs_through_the_same_runner(toy_reference, tmp_path):
    config, records = toy_reference
    assert len(records) == 6 * (1 + 2)  # the stochastic method is repeated
    assert {r["method"] for r in records} == {"toy-hint", "toy-noisy"}
    for record in records:  # the family's info keys and the agent's stats are recorded
        assert record["abs_error"] is not None and record["guesses"] >= 1
        assert record["acts"] == record["guesses"] and record["error"] is None
    noisy = {r["repeat"]: r["abs_error"] for r in records if r["method"] == "toy-noisy"}
    assert len(set(noisy.values())) == 2  # repeats draw different noise
    assert {r["column"] for r in records} == {"guess -"}  # the family's hooks name columns
    report = write_report(_run_dir_of(config, tmp_path, records))
    assert f"| toy-hint | {TOY_GUESS} -" in report and "mean abs error" in report
    assert "- toy: hidden numbers in [-1, 1], four guesses" in report


def test_a_setting_of_another_family_is_refused_in_one_line():
    with pytest.raises(
        InputError, match=r"--perturbed .* applies to manipulation tasks, not to toy"
    ):
        _toy_config(perturbed=True)


def _run_dir_of(config: BenchConfig, tmp_path: Path, records: list[dict]) -> Path:
    store = ResultStore.open(tmp_path / "report", config)
    store.extend(records)
    return store.run_dir


def test_a_second_family_is_identical_across_workers_and_processes(toy_reference, tmp_path):
    config, records = toy_reference
    wide = _run(config, tmp_path / "w2", workers=2)
    procs = _run(config, tmp_path / "p2", processes=2)
    assert _comparable(wide) == _comparable(records) == _comparable(procs)


@pytest.mark.parametrize("options", [dict(workers=2), dict(processes=2)])
def test_reset_failures_and_nan_observations_are_recorded(toy_reference, tmp_path, options):
    config, clean = toy_reference
    base = config.base_seed
    broken = dataclasses.replace(
        config, env_kwargs={"fail_reset_seeds": [base + 1], "nan_seeds": [base + 4]}
    )
    records = _run(broken, tmp_path / "broken", **options)
    assert len(records) == len(clean)
    for record in records:
        if record["env_seed"] == base + 1:
            assert "simulated reset failure" in record["error"] and not record["success"]
        elif record["env_seed"] == base + 4:
            assert "NaN" in record["error"] and not record["success"]
        else:
            assert record["error"] is None
    others = [r for r in records if r["env_seed"] not in (base + 1, base + 4)]
    expected = [r for r in clean if r["env_seed"] not in (base + 1, base + 4)]
    assert _comparable(others) == _comparable(expected)


@pytest.mark.parametrize("options", [dict(workers=2), dict(processes=2)])
def test_manipulation_reset_failures_and_nan_observations(tiny_checkpoint, tmp_path, options):
    from tests.benchmark.crashing_env import NAN_ID, RESET_CRASH_ID

    kwargs = dict(methods=("kdpe",), episodes=4, base_seed=30, repeats=1)
    crash = _run(
        _config(tiny_checkpoint, env_id=f"tests.benchmark.crashing_env:{RESET_CRASH_ID}", **kwargs),
        tmp_path / "reset",
        **options,
    )
    nan = _run(
        _config(tiny_checkpoint, env_id=f"tests.benchmark.crashing_env:{NAN_ID}", **kwargs),
        tmp_path / "nan",
        **options,
    )
    clean = _run(_config(tiny_checkpoint, **kwargs), tmp_path / "clean", **options)
    by_seed = lambda rs: {r["env_seed"]: r for r in rs}  # noqa: E731
    crash, nan, clean = by_seed(crash), by_seed(nan), by_seed(clean)
    for seed in (30, 33):  # multiples of 3 fail in reset
        assert "scene-building failure" in crash[seed]["error"] and crash[seed]["steps"] == 0
    assert "nan" in nan[31]["error"].lower()
    keys = ("success", "steps", "choices", "score_chosen_mean", "error")
    for seed in (31, 32):
        assert {k: crash[seed][k] for k in keys} == {k: clean[seed][k] for k in keys}
    for seed in (30, 32, 33):
        assert {k: nan[seed][k] for k in keys} == {k: clean[seed][k] for k in keys}


def test_settings_name_repeats_only_where_a_method_repeats(tmp_path: Path):
    from kdpe_gym.benchmark.report import settings_text

    config = _config(tmp_path / "ckpt")
    record = {"env_id": "kdpe_gym/PersonalizedRetrieval-v0", "task": "PersonalizedRetrieval",
              "quality": "compact 5", "wall_time": 1.0}  # fmt: skip
    retrieval = settings_text(config, [{**record, "method": "image"}])
    assert "repeats" not in retrieval
    manipulation = settings_text(config, [{**record, "env_id": TOY, "method": "dp"}])
    assert "- repeats of stochastic methods (DP): 2" in manipulation
