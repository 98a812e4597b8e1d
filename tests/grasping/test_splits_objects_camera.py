"""Object sets, the split function, the camera's geometry and the cloud resampling."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.grasping import (
    NUM_VIEWS,
    TRAIN_VIEWS,
    list_models,
    load_model,
    object_set,
    render_view,
    sample_episode,
    split_members,
    split_of,
    view_rotation,
)
from kdpe_gym.grasping.camera import CameraSpec, look_at_pose, resample_cloud
from kdpe_gym.grasping.objects import (
    MAX_GRASP_WIDTH,
    PROCEDURAL_FAMILIES,
    ObjectSet,
    _load_cached,
    box_model,
    narrowest_width,
)

# --------------------------------------------------------------------------- objects


def test_procedural_set_has_eight_families_of_32_listed_without_building() -> None:
    _load_cached.cache_clear()
    models = list_models()
    assert len(models) == 256 >= 200
    assert object_set("procedural").families == PROCEDURAL_FAMILIES
    assert all(m.index == i for i, m in enumerate(models))
    assert _load_cached.cache_info().currsize == 0  # listing builds nothing


@pytest.mark.parametrize("family", PROCEDURAL_FAMILIES)
def test_procedural_models_fit_the_aperture_and_are_deterministic(family) -> None:
    models = [m for m in list_models() if m.family == family][:4]
    for info in models:
        model = load_model("procedural", info.index)
        assert narrowest_width(model.vertices) <= MAX_GRASP_WIDTH + 1e-9
        if family not in ("mug", "lt_block"):  # (their bodies / arms fit, not the whole)
            # the two smaller sizes fit the aperture: a side fits whichever face it rests on
            assert np.sort(model.extents)[1] <= 0.085
        assert 200 <= model.density <= 900
        centre = (model.vertices.max(0) + model.vertices.min(0)) / 2
        assert np.allclose(centre, 0, atol=1e-9)
        for v, f in zip(model.parts_vertices, model.parts_faces, strict=True):
            assert trimesh.Trimesh(v, f).is_convex
    rebuilt = ObjectSet("procedural", object_set("procedural").models)
    _load_cached.cache_clear()
    again = rebuilt.load(models[0].index)
    assert np.array_equal(again.vertices, load_model("procedural", models[0].index).vertices)


def test_surface_samples_lie_on_the_union_surface() -> None:
    box = box_model((0.04, 0.06, 0.1))
    pts, nrm = box.sample_surface(2000, seed=1, with_normals=True)
    half = np.array([0.02, 0.03, 0.05])
    on_face = np.isclose(np.abs(pts), half, atol=1e-9).any(axis=1)
    assert on_face.all() and np.allclose(np.linalg.norm(nrm, axis=1), 1)
    assert np.array_equal(pts, box.sample_surface(2000, seed=1))
    mug = load_model("procedural", PROCEDURAL_FAMILIES.index("mug") * 32)
    pts = mug.sample_surface(4000, seed=0)
    # no point lies strictly inside another part (the union's surface only)
    for pn, pd in mug._part_planes():
        inside = np.all(pts @ pn.T - pd < -1e-4, axis=1)
        assert not inside.any()


def test_robosuite_set_loads_its_six_meshes() -> None:
    objs = object_set("robosuite")
    assert [m.name for m in objs.models] == ["bottle", "bread", "can", "cereal", "lemon", "milk"]
    with pytest.warns(UserWarning, match="coacd"):
        _load_cached.cache_clear()
        milk = objs.load(5)
    assert 0.10 < milk.extents.max() < 0.2
    assert milk.surface is not None


def test_user_folder_families_scale_and_errors(tmp_path) -> None:
    (tmp_path / "tools").mkdir()
    trimesh.creation.box((30, 50, 120)).export(tmp_path / "tools" / "block_mm.stl")
    trimesh.creation.cylinder(0.02, 0.1).export(tmp_path / "can.obj")
    objs = object_set(tmp_path)
    assert [(m.name, m.family) for m in objs.models] == [
        ("can.obj", "user"),
        ("tools/block_mm.stl", "tools"),
    ]
    with pytest.warns(UserWarning, match="convex hull"):
        block = objs.load(1)
    assert np.allclose(np.sort(block.extents), [0.03, 0.05, 0.12], atol=1e-6)  # mm → m
    with pytest.raises(MissingInputError):
        object_set(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no"):
        object_set(tmp_path / "empty")


# --------------------------------------------------------------------------- splits


def test_a_quarter_of_every_family_is_held_out() -> None:
    objs = object_set("procedural")
    held = [m for m in objs.models if split_of(objs, m.index, 0) == "holdout_models"]
    assert len(held) == 64
    for family in objs.families:
        assert sum(m.family == family for m in held) == 8


def test_split_is_a_pure_function_and_matches_the_members() -> None:
    for split in ("train", "holdout_views", "holdout_models"):
        models, views = split_members("procedural", split)
        assert views and models
        for m in models[:5]:
            for v in views[:3] + views[-3:]:
                assert split_of("procedural", m, v) == split
        for seed in range(20):
            pair = sample_episode("procedural", split, seed)
            assert pair == sample_episode("procedural", split, seed)
            assert split_of("procedural", *pair) == split
    assert split_members("procedural", "train")[1] == tuple(range(TRAIN_VIEWS))
    assert split_members("procedural", "holdout_models")[1] == tuple(range(NUM_VIEWS))
    with pytest.raises(ValueError, match="split must be one of"):
        split_members("procedural", "test")


def test_holdout_views_are_disjoint_from_training_views_about_all_axes() -> None:
    train = np.stack([view_rotation(v) for v in range(TRAIN_VIEWS)])
    hold = np.stack([view_rotation(v) for v in range(TRAIN_VIEWS, NUM_VIEWS)])
    cos = (np.einsum("aij,bij->ab", train, hold) - 1) / 2
    closest = np.degrees(np.arccos(np.clip(cos, -1, 1))).min()
    assert closest > 20.0
    for rots in (train, hold):
        assert np.allclose(np.einsum("aji,ajk->aik", rots, rots), np.eye(3), atol=1e-12)
    # the lattice turns about x, y and z
    from kdpe_gym.grasping.splits import view_euler

    eulers = np.array([view_euler(v) for v in range(NUM_VIEWS)])
    assert all(len(np.unique(np.round(eulers[:, k], 6))) >= 4 for k in range(3))


# --------------------------------------------------------------------------- camera


def test_resampling_to_exactly_n_points() -> None:
    rng = np.random.default_rng(0)
    many = rng.normal(size=(5000, 3))
    out = resample_cloud(many, 2048)
    assert out.shape == (2048, 3) and out.dtype == np.float32
    assert len(np.unique(out, axis=0)) == 2048
    assert np.array_equal(out, resample_cloud(many, 2048))
    few = rng.normal(size=(100, 3))
    rep = resample_cloud(few, 250)
    assert np.array_equal(rep[:100], few.astype(np.float32))
    assert np.array_equal(rep[100:200], few.astype(np.float32))
    assert np.array_equal(resample_cloud(np.zeros((0, 3)), 7), np.zeros((7, 3), np.float32))


def test_camera_pose_looks_at_its_target_with_opencv_axes() -> None:
    spec = CameraSpec()
    target = np.array([0.1, 0.2, 0.85])
    pose = look_at_pose(spec, target)
    rot, pos = pose[:3, :3], pose[:3, 3]
    assert np.allclose(rot.T @ rot, np.eye(3))
    assert np.isclose(np.linalg.det(rot), 1)
    assert np.isclose(np.linalg.norm(target - pos), spec.distance)
    assert np.allclose(rot[:, 2], (target - pos) / spec.distance)  # z forward
    assert rot[2, 1] < 0  # image y points down in the world
    k = spec.intrinsics()
    assert k[0, 2] == spec.width / 2 and k[1, 2] == spec.height / 2
    assert spec.fov_y() < spec.fov_x


def test_render_view_api_matches_the_env_cloud() -> None:
    import gymnasium as gym

    import kdpe_gym  # noqa: F401

    env = gym.make("kdpe_gym/GraspPartialView-v0")
    obs, info = env.reset(seed=6)
    view = render_view("procedural", info["model_index"], info["view_index"])
    assert np.array_equal(view.points(2048), obs["points"])
    assert view.num_visible == info["num_visible"]
    assert np.allclose(view.camera_pose, obs["camera_pose"])
    assert view.split == "train"
    assert np.array_equal(
        view.ground_truth_points(1000, seed=3), view.ground_truth_points(1000, seed=3)
    )
