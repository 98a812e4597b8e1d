"""The rerun logging API: entity paths, one strip per member, colours that follow the scores."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.wrappers.policies import DecisionRecord
from kdpe_gym.viz import (
    ScoreScale,
    gripper_outline,
    log_decision_record,
    log_grasps,
    log_point_cloud,
    log_population,
    score_population,
)
from kdpe_gym.viz.colors import CHOSEN_COLOR, packed_rgba
from tests.viz.populations import two_mode_view
from tests.viz.recording_reader import read_recording, unpack_colors


def _record(tmp_path, name, log) -> dict[str, list[dict]]:
    """Run ``log(rec)`` into a fresh file recording and read it back."""
    path = tmp_path / f"{name}.rrd"
    rec = rr.RecordingStream("kdpe_gym_test", recording_id=name)
    rec.save(path)
    rec.set_time("env_step", sequence=0)
    log(rec)
    rec.flush()
    rec.disconnect()
    return read_recording(path)


def test_population_is_one_strip_per_member_coloured_by_score(tmp_path):
    view = two_mode_view(n=9, index=2)
    scores = score_population(view, "kdpe")
    scale = ScoreScale.fit(scores, "log rho")
    rows = _record(tmp_path, "pop", lambda rec: log_population(rec, "world/pop", view, scores))
    for part in ("trajectories", "unexecuted", "waypoints", "frames", "chosen", "scores"):
        assert f"/world/pop/{part}" in rows, part
    (row,) = rows["/world/pop/trajectories"]
    assert len(row["LineStrips3D:strips"]) == 9
    executed = view.executed_actions[:, :, :3]
    np.testing.assert_allclose(np.asarray(row["LineStrips3D:strips"]), executed, atol=1e-6)
    colors = unpack_colors(row["LineStrips3D:colors"])
    np.testing.assert_array_equal(colors, scale.rgba_bytes(scores))
    # viridis: the densest member is the yellowest (highest red+green), the sparsest the darkest
    brightness = colors[:, :2].astype(int).sum(axis=1)
    assert brightness[np.argmax(scores)] == brightness.max()
    assert np.argmin(brightness) == np.argmin(scores) == 8  # the outlier
    (chosen,) = rows["/world/pop/chosen"]
    np.testing.assert_allclose(chosen["LineStrips3D:strips"][0], executed[2], atol=1e-6)
    assert chosen["LineStrips3D:colors"] == [int(packed_rgba(CHOSEN_COLOR[None])[0])]
    (bars,) = rows["/world/pop/scores"]
    np.testing.assert_allclose(bars["BarChart:values"][0]["buffer"], scores)


def test_colours_change_with_the_scores(tmp_path):
    view = two_mode_view(n=6)
    low = np.arange(6.0)
    a = _record(tmp_path, "a", lambda rec: log_population(rec, "p", view, low))
    b = _record(tmp_path, "b", lambda rec: log_population(rec, "p", view, low[::-1].copy()))
    ca = unpack_colors(a["/p/trajectories"][0]["LineStrips3D:colors"])
    cb = unpack_colors(b["/p/trajectories"][0]["LineStrips3D:colors"])
    np.testing.assert_array_equal(ca, cb[::-1])
    assert not np.array_equal(ca, cb)


def test_waypoints_show_the_gripper_and_frames_the_orientation(tmp_path):
    view = two_mode_view(n=4)
    rows = _record(tmp_path, "wp", lambda rec: log_population(rec, "p", view, frame_waypoints=3))
    (points,) = rows["/p/waypoints"]
    assert len(points["Points3D:positions"]) == 4 * 8
    grip = view.executed_actions[:, :, -1].reshape(-1)
    radii = np.asarray(points["Points3D:radii"])
    assert radii[grip > 0].min() > radii[grip < 0].max()
    colors = unpack_colors(points["Points3D:colors"])
    assert colors[grip > 0, :3].max() < colors[grip < 0, :3].min()  # closed is dark
    (frames,) = rows["/p/frames"]
    assert len(frames["Arrows3D:vectors"]) == 4 * 3 * 3  # members × waypoints × axes
    # the top-down gripper's z axis points down
    z_axes = np.asarray(frames["Arrows3D:vectors"])[-12:]
    assert np.all(z_axes[:, 2] < 0)
    # no scores: every member is the neutral grey
    strips = unpack_colors(rows["/p/trajectories"][0]["LineStrips3D:colors"])
    assert len({tuple(c) for c in strips}) == 1


def test_wrong_number_of_scores_is_refused(tmp_path):
    view = two_mode_view(n=5)
    rec = rr.RecordingStream("kdpe_gym_test")
    rec.save(tmp_path / "x.rrd")
    with pytest.raises(InputError, match="4 scores for a population of 5"):
        log_population(rec, "p", view, np.zeros(4))


def test_point_cloud_coloured_by_confidence(tmp_path):
    points = np.random.default_rng(0).normal(size=(50, 3))
    confidence = np.linspace(0, 1, 50)
    rows = _record(
        tmp_path, "pc", lambda rec: log_point_cloud(rec, "cloud", points, confidence=confidence)
    )
    (row,) = rows["/cloud"]
    colors = unpack_colors(row["Points3D:colors"])
    np.testing.assert_array_equal(colors, ScoreScale("c", 0, 1).rgba_bytes(confidence))
    np.testing.assert_allclose(row["Points3D:positions"], points, atol=1e-6)
    with pytest.raises(InputError, match="49 confidences for 50 points"):
        log_point_cloud(rr.RecordingStream("x"), "c", points, confidence=confidence[1:])


def test_grasps_are_gripper_outlines_with_the_chosen_one_highlighted(tmp_path):
    positions = np.array([[0.0, 0.0, 0.1], [0.1, 0.0, 0.1], [0.2, 0.0, 0.1]])
    rotations = np.tile(np.eye(3), (3, 1, 1))
    scores = np.array([0.1, 0.9, 0.5])
    rows = _record(
        tmp_path,
        "grasp",
        lambda rec: log_grasps(rec, "g", positions, rotations, 0.05, scores, chosen=1),
    )
    (candidates,) = rows["/g/candidates"]
    assert len(candidates["LineStrips3D:strips"]) == 3 * 2
    colors = unpack_colors(candidates["LineStrips3D:colors"])
    assert np.argmax(colors[::2, :2].astype(int).sum(axis=1)) == 1  # best score is yellowest
    (chosen,) = rows["/g/chosen"]
    fingers = np.asarray(chosen["LineStrips3D:strips"][0])
    # fingertips are 5 cm apart along the closing axis (y), through the grasp centre
    np.testing.assert_allclose(fingers[0] - fingers[-1], [0, 0.05, 0], atol=1e-6)
    np.testing.assert_allclose((fingers[0] + fingers[-1]) / 2, positions[1], atol=1e-6)


def test_gripper_outline_follows_the_hand_frame():
    rotation = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # approach = z
    fingers, stem = gripper_outline(np.zeros(3), rotation, 0.08)
    assert fingers[1][2] == pytest.approx(-0.06)  # finger base 6 cm behind the tip
    assert np.linalg.norm(fingers[0] - fingers[3]) == pytest.approx(0.08)
    assert stem[1][2] < stem[0][2]


def test_decision_record_as_kept(tmp_path):
    view = two_mode_view(n=5, index=3)
    executed = view.executed_actions
    scores = np.exp(score_population(view, "kdpe"))
    record = DecisionRecord(
        env_index=0,
        episode_seed=7,
        decision=0,
        env_step=0,
        method="kdpe",
        index=3,
        scores=scores,
        last_actions=executed[:, -1],
        chosen=executed[3],
    )
    rows = _record(tmp_path, "rec", lambda rec: log_decision_record(rec, "d", record))
    (last,) = rows["/d/last_actions"]
    assert len(last["Points3D:positions"]) == 5
    colors = unpack_colors(last["Points3D:colors"])
    brightness = colors[:, :2].astype(int).sum(axis=1)
    assert brightness[np.argmax(scores)] == brightness.max()
    (chosen,) = rows["/d/chosen"]
    np.testing.assert_allclose(chosen["LineStrips3D:strips"][0], executed[3, :, :3], atol=1e-6)
    assert rows["/d/summary/index"][0]["Scalars:scalars"] == [3.0]


def test_gripper_outline_tip_offset_moves_the_fingertips_forward():
    from kdpe_gym.viz import HandGeometry

    fingers, _ = gripper_outline(np.zeros(3), np.eye(3), 0.04, HandGeometry(tip_offset=0.01))
    np.testing.assert_allclose(fingers[0], [0.01, 0.02, 0.0])
    np.testing.assert_allclose(fingers[3], [0.01, -0.02, 0.0])
