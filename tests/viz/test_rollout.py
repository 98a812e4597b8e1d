"""kdpe-gym view rollout: a tiny rollout recorded, read back, and checked against the policy."""

from __future__ import annotations

import numpy as np
import pytest

import tests.manipulation.wrappers.toy_env  # noqa: F401  (registers the toy env)
from kdpe_gym.cli import main
from kdpe_gym.selection import KDPESelector
from kdpe_gym.viz import RolloutSettings, replay_rollout, score_population
from kdpe_gym.viz.colors import ScoreScale
from kdpe_gym.viz.rollout import build_policy, make_env
from tests.viz.recording_reader import read_recording, unpack_colors

TOY = "tests.manipulation.wrappers.toy_env:KDPEToyReach-v0"


def test_capturing_populations_changes_no_choice(tiny_checkpoint):
    settings = RolloutSettings(str(tiny_checkpoint), TOY, env_seed=5, population=5, max_steps=20)
    steps = list(replay_rollout(settings))
    decisions = [s.decision for s in steps if s.decision is not None]
    assert len(decisions) == 3  # steps 0, 8, 16
    assert [d.view.env_step for d in decisions] == [0, 8, 16]
    # the same policy without the capture, on the same seeds
    from kdpe_gym.manipulation.wrappers.policies import KDPEPolicy

    env = make_env(settings)
    plain = KDPEPolicy.from_pretrained(tiny_checkpoint, population_size=5, seed=5)
    obs, _ = env.reset(seed=5)
    plain.reset(seed=5)
    actions = []
    for _ in range(20):
        actions.append(plain.act(obs))
        obs, *_ = env.step(actions[-1])
    env.close()
    assert [r.index for r in plain.records] == [d.view.index for d in decisions]
    replayed = np.stack([s.action for s in steps if s.action is not None])
    np.testing.assert_array_equal(replayed, np.stack(actions))
    for d, record in zip(decisions, plain.records, strict=True):
        view = d.view
        assert view.actions.shape == (5, 16, 10)
        np.testing.assert_array_equal(view.executed_actions[:, -1], record.last_actions)
        np.testing.assert_array_equal(view.executed_actions[view.index], record.chosen)
        assert KDPESelector().select(view.executed_actions).index == view.index
    assert steps[-1].env_step == 20 and steps[-1].action is None


def test_view_rollout_writes_populations_coloured_by_density(tiny_checkpoint, tmp_path, capsys):
    out, png = tmp_path / "view.rrd", tmp_path / "view.png"
    args = [
        "view", "rollout", "--checkpoint", str(tiny_checkpoint), "--task", TOY, "--seed", "2",
        "--population", "6", "--max-steps", "12", "--cameras", "", "--cloud-cameras", "",
        "--sigma-pos", "0.01,0.2", "--out", str(out), "--png", str(png), "--threads", "1",
    ]  # fmt: skip
    assert main(args) == 0
    assert "2 decisions" in capsys.readouterr().out
    rows = read_recording(out)
    strips = rows["/world/population/trajectories"]
    assert [r["env_step"] for r in strips] == [0, 8]
    # the same rollout replayed here: the recording's colours are its KDPE log densities
    settings = RolloutSettings(str(tiny_checkpoint), TOY, env_seed=2, population=6, max_steps=12)
    views = [s.decision.view for s in replay_rollout(settings) if s.decision is not None]
    for row, chosen, view in zip(strips, rows["/world/population/chosen"], views, strict=True):
        assert len(row["LineStrips3D:strips"]) == 6
        np.testing.assert_allclose(
            row["LineStrips3D:strips"], view.executed_actions[:, :, :3], atol=1e-6
        )
        scores = score_population(view, "kdpe")
        colors = unpack_colors(row["LineStrips3D:colors"])
        np.testing.assert_array_equal(colors, ScoreScale.fit(scores, "s").rgba_bytes(scores))
        assert view.index == int(np.argmax(scores))  # KDPE executes the densest
        np.testing.assert_allclose(
            chosen["LineStrips3D:strips"][0], view.executed_actions[view.index, :, :3], atol=1e-6
        )
    for label in ("pos0.01_rot0.25_grip1", "pos0.2_rot0.25_grip1"):
        assert len(rows[f"/world/bandwidths/{label}/trajectories"]) == 2
        assert len(rows[f"/metrics/bandwidths/{label}/agrees"]) == 2
    for name in ("kdpe/chosen", "kdpe/gap", "tr-kdpe/chosen", "spread_pos"):
        assert len(rows[f"/metrics/{name}"]) == 2
    assert len(rows["/world/eef/path"]) == 13  # steps 0..12
    assert any(k.startswith("ViewCoordinates") for k in rows["/world"][0])  # z-up world
    assert png.stat().st_size > 10_000


@pytest.mark.slow
def test_lift_rollout_has_the_scene_cloud_and_cameras(tiny_checkpoint, tmp_path):
    out = tmp_path / "lift.rrd"
    args = [
        "view", "rollout", "--checkpoint", str(tiny_checkpoint), "--task", "Lift",
        "--seed", "1", "--population", "4", "--max-steps", "9", "--image-size", "64",
        "--cameras", "agentview", "--cloud-cameras", "agentview,sideview", "--out", str(out),
        "--color-by", "tr-kdpe", "--threads", "1",
    ]  # fmt: skip
    assert main(args) == 0
    rows = read_recording(out)
    clouds = rows["/world/scene/cloud"]
    assert [r["env_step"] for r in clouds] == [0, 8]
    assert len(clouds[0]["Points3D:positions"]) > 1000
    assert len(rows["/world/cameras/agentview/image"]) == 10
    assert rows["/world/cameras/sideview"][0]["Pinhole:image_from_camera"] is not None
    assert len(rows["/world/cameras/sideview/image"]) == 2  # a cloud camera: at decisions
    assert len(rows["/world/cameras/agentview"]) == 10  # an image camera: pose every step
    assert "Tr-KDPE" in rows["/decision/info"][0]["TextDocument:text"][0]


def test_replay_from_a_benchmark_run_matches_its_records(tiny_checkpoint, tmp_path, capsys):
    run = tmp_path / "run"
    bench = [
        "bench", "--tasks", TOY, "--checkpoints", f"ph={tiny_checkpoint}", "--methods",
        "kdpe,dp", "--episodes", "2", "--repeats", "1", "--population", "4", "--videos", "0",
        "--threads", "1", "--out", str(run),
    ]  # fmt: skip
    assert main(bench) == 0
    capsys.readouterr()
    out = tmp_path / "replay.rrd"
    view = [
        "view", "rollout", "--run", str(run), "--episode", "1", "--method", "dp",
        "--cameras", "", "--cloud-cameras", "", "--out", str(out),
    ]  # fmt: skip
    assert main(view) == 0
    printed = capsys.readouterr()
    assert "replay matches the run's records" in printed.out, printed
    assert out.exists()


def test_bad_rollout_arguments_are_one_line_errors(tiny_checkpoint, tmp_path, capsys):
    assert main(["view", "rollout"]) == 2
    assert "--checkpoint" in capsys.readouterr().err
    assert main(["view", "rollout", "--run", str(tmp_path), "--episode", "0"]) == 2
    assert "run.json missing" in capsys.readouterr().err
    bad_out = [
        "view",
        "rollout",
        "--checkpoint",
        str(tiny_checkpoint),
        "--task",
        TOY,
        "--cameras",
        "",
        "--cloud-cameras",
        "",
        "--out",
        str(tmp_path / "x.txt"),
    ]
    assert main(bad_out) == 2
    assert ".rrd" in capsys.readouterr().err
    cams = [
        "view",
        "rollout",
        "--checkpoint",
        str(tiny_checkpoint),
        "--task",
        TOY,
        "--out",
        str(tmp_path / "y.rrd"),
    ]
    assert main(cams) == 2
    assert "no robosuite scene" in capsys.readouterr().err


def test_build_policy_uses_the_settings(tiny_checkpoint):
    policy, capture = build_policy(
        RolloutSettings(str(tiny_checkpoint), TOY, method="tr-kdpe", population=3)
    )
    assert policy.population_size == 3 and policy.selector.name == "tr-kdpe"
    assert capture.n_action_steps == 8 and capture.last is None


def test_a_population_of_one_is_drawn_uncoloured(tiny_checkpoint, tmp_path):
    out = tmp_path / "one.rrd"
    png = tmp_path / "one.png"
    args = ["view", "rollout", "--checkpoint", str(tiny_checkpoint), "--task", TOY,
            "--method", "dp", "--population", "1", "--max-steps", "4", "--cameras", "",
            "--cloud-cameras", "", "--out", str(out), "--png", str(png)]  # fmt: skip
    assert main(args) == 0
    (row,) = read_recording(out)["/world/population/trajectories"]
    assert len(row["LineStrips3D:strips"]) == 1
