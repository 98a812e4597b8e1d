"""The README's main job end to end at toy sizes: collect → train → bench → report, resumable."""

import json

import pytest

from kdpe_gym.main_job import MainJobSettings, run_main_job


@pytest.mark.slow
def test_main_job_runs_end_to_end_and_resumes(tmp_path):
    settings = MainJobSettings(
        demos=2, train_steps=2, episodes=1, repeats=2, population=2, max_steps=10, videos=1
    )
    report = run_main_job(tmp_path, settings)
    for label in ("| DP |", "| KDPE |", "| Tr-KDPE |", "| KDPE-OOD |", "Lift ph", "Lift mh"):
        assert label in report
    bench = tmp_path / "bench"
    assert (bench / "success.png").exists() and (bench / "results.csv").exists()
    assert len(list((bench / "videos").glob("*.mp4"))) == 8  # one per method and checkpoint
    records = (bench / "records.jsonl").read_text().splitlines()
    assert len(records) == 2 * (2 + 1 + 1 + 1)
    # A second run finds every stage done and reruns nothing.
    again = run_main_job(tmp_path, settings)
    assert (bench / "records.jsonl").read_text().splitlines() == records
    assert again.split("Main job stage times")[0] == report.split("Main job stage times")[0]
    assert {json.loads(r)["max_steps"] for r in records} == {10}


def test_default_horizon_is_shortened_for_lift_only():
    from kdpe_gym.main_job import default_max_steps
    from kdpe_gym.registry import task_spec

    assert default_max_steps("Lift") == task_spec("Lift").quick_horizon == 300
    assert default_max_steps("Can") == 400 and default_max_steps("StackThree") == 700
    with pytest.raises(ValueError, match="Juggle"):
        default_max_steps("Juggle")
