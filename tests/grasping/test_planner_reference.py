"""The planner's output is pinned: on seeded clouds of the env (partial views with the camera's
viewpoint, complete ground-truth clouds without one; the 2F-85 and the Panda hand) its candidates
— order, centre, rotation, width, score and its parts, closing indices — equal the stored ones.

The clouds and the values are in ``data/planner_reference.npz``; the clouds are stored, so the
test does not depend on the simulator. Rewrite the values (only when the planner's output is meant
to change) with ``python -m tests.grasping.test_planner_reference``; add ``--recapture`` to render
new clouds from the env as well.

Integers (order, labels, closing indices) must match exactly. Floats are compared at
``FLOAT_ATOL``: they come from 3×3 eigen-decompositions and small matrix products whose last bits
depend on the BLAS kernel and the SIMD path of the CPU. An eigenvector whose eigenvalue is
separated by a relative gap g moves by about 1e-16 / g; the planner treats gaps below
``FLAT_PATCH`` (1e-6) as flat patches with a world-fixed axis, so no float here can move by more
than about 1e-10. Measured across OpenBLAS's Haswell, Sandybridge and Prescott kernels and with
numpy's AVX/AVX2/FMA paths off, the largest difference was 3e-13.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kdpe_gym.grasping import PlannerConfig, plan_grasps
from kdpe_gym.grasping.gripper import HANDS

REFERENCE = Path(__file__).parent / "data" / "planner_reference.npz"

# (case, hand, split, env seed, cloud): "partial" plans on the observation with the camera as
# viewpoint, "complete" on 2048 ground-truth points with none (the oracle's path).
CASES = (
    ("partial_train_0", "robotiq85", "train", 0, "partial"),
    ("partial_holdout_models_1", "robotiq85", "holdout_models", 1, "partial"),
    ("complete_holdout_views_2", "robotiq85", "holdout_views", 2, "complete"),
    ("panda_partial_train_3", "panda", "train", 3, "partial"),
    ("panda_complete_train_4", "panda", "train", 4, "complete"),
)
TABLE = 0.8
PLANNER_SEED = 7
FLOAT_ATOL = 1e-9
FIELDS = ("centre", "rotation", "width", "score", "antipodal", "quality", "centring", "depth")


def _plan(points: np.ndarray, viewpoint: np.ndarray | None, hand: str) -> dict[str, np.ndarray]:
    cands = plan_grasps(
        points,
        viewpoint=viewpoint,
        table_height=TABLE,
        config=PlannerConfig(hand=HANDS[hand]),
        seed=PLANNER_SEED,
    )
    out = {f: np.array([getattr(c, f) for c in cands]) for f in FIELDS}
    out["num_viable"] = np.array([c.num_viable for c in cands], dtype=np.int64).reshape(-1, 2)
    out["sample"] = np.array([c.sample for c in cands]).reshape(-1, 3)
    out["closing_count"] = np.array([len(c.closing_indices) for c in cands], dtype=np.int64)
    out["closing"] = (
        np.concatenate([c.closing_indices for c in cands]) if cands else np.zeros(0, np.int64)
    )
    return out


def _viewpoint(stored: np.ndarray) -> np.ndarray | None:
    return None if np.isnan(stored).any() else stored


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(REFERENCE) as data:
        return dict(data)


@pytest.mark.parametrize("case", [c[0] for c in CASES])
def test_planner_output_is_unchanged(reference, case) -> None:
    hand = next(c[1] for c in CASES if c[0] == case)
    got = _plan(reference[f"{case}/points"], _viewpoint(reference[f"{case}/viewpoint"]), hand)
    assert len(got["score"]) > 10  # a real search, not an empty answer
    for key, value in got.items():
        expected = reference[f"{case}/{key}"]
        assert value.shape == expected.shape, key
        if value.dtype.kind == "f":
            np.testing.assert_allclose(value, expected, rtol=0, atol=FLOAT_ATOL, err_msg=key)
        else:
            np.testing.assert_array_equal(value, expected, err_msg=key)


def _capture(split: str, hand: str, seed: int, kind: str) -> tuple[np.ndarray, np.ndarray]:
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)

    env = gym.make("kdpe_gym/GraspPartialView-v0", split=split, hand=hand)
    obs, _ = env.reset(seed=seed)
    if kind == "partial":
        points, viewpoint = obs["points"], obs["camera_pose"][:3, 3].astype(np.float64)
    else:
        points = env.unwrapped.ground_truth_points(2048).astype(np.float32)
        viewpoint = np.full(3, np.nan)
    env.close()
    return points, viewpoint


def _write_reference(recapture: bool) -> None:
    """Save the planner's current output on the stored clouds (or on newly captured ones)."""
    stored = {} if recapture or not REFERENCE.exists() else dict(np.load(REFERENCE))
    arrays: dict[str, np.ndarray] = {}
    for case, hand, split, seed, kind in CASES:
        if f"{case}/points" in stored:
            points, viewpoint = stored[f"{case}/points"], stored[f"{case}/viewpoint"]
        else:
            points, viewpoint = _capture(split, hand, seed, kind)
        arrays[f"{case}/points"] = points
        arrays[f"{case}/viewpoint"] = viewpoint
        for key, value in _plan(points, _viewpoint(viewpoint), hand).items():
            arrays[f"{case}/{key}"] = value
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    import sys

    _write_reference(recapture="--recapture" in sys.argv[1:])
