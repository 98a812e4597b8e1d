"""The env's per-step rotation helpers give exactly what the geometry package gives."""

from __future__ import annotations

import numpy as np
import pytest

from kdpe_gym.geometry.rotations import canonicalize_quaternion, rotation_6d_to_matrix
from kdpe_gym.manipulation.envs.fast_rotations import (
    check_rotation_6d,
    rotation_6d_matrix,
    unit_quaternion_on_hemisphere,
)

TOP_DOWN = np.array([1.0, 0.0, 0.0, 0.0])


def test_quaternions_are_bit_identical_to_the_geometry_package() -> None:
    rng = np.random.default_rng(0)
    singles = rng.normal(size=(3000, 4))
    singles[::3] = TOP_DOWN + rng.normal(0, 1e-3, (1000, 4))  # around the reference
    for q in singles:
        expected = canonicalize_quaternion(q, reference=TOP_DOWN)
        assert np.array_equal(unit_quaternion_on_hemisphere(q, TOP_DOWN), expected)
        assert np.array_equal(unit_quaternion_on_hemisphere(q), canonicalize_quaternion(q))
    batch = rng.normal(size=(500, 3, 4))
    assert np.array_equal(unit_quaternion_on_hemisphere(batch), canonicalize_quaternion(batch))


def test_quaternion_signs_follow_the_hemisphere() -> None:
    q = np.array([0.0, 0.0, 0.0, -2.0])
    np.testing.assert_array_equal(unit_quaternion_on_hemisphere(q), [0, 0, 0, 1])
    flipped = unit_quaternion_on_hemisphere(np.array([-1.0, 0.0, 0.0, 0.1]), TOP_DOWN)
    assert flipped[0] > 0 and flipped[3] < 0
    with pytest.raises(ValueError, match="zero-norm"):
        unit_quaternion_on_hemisphere(np.zeros(4))


@pytest.mark.parametrize(
    "rot6d",
    [
        [0, 0, 0, 0, 1, 0],  # zero first vector
        [1, 0, 0, 2, 0, 0],  # parallel
        [1, 0, 0, -3e-9, 0, 0],  # antiparallel and tiny
        [0, 0, 0, 0, 0, 0],
        [1, 0, 0, 0, 0, 0],  # zero second vector
    ],
)
def test_degenerate_rotations_are_refused_like_the_geometry_package(rot6d: list[float]) -> None:
    values = np.asarray(rot6d, dtype=np.float64)
    with pytest.raises(ValueError, match="degenerate"):
        rotation_6d_to_matrix(values)
    with pytest.raises(ValueError, match="degenerate"):
        check_rotation_6d(values)


def test_valid_rotations_pass_both_checks() -> None:
    rng = np.random.default_rng(1)
    for values in rng.normal(size=(2000, 6)):
        rotation_6d_to_matrix(values)
        check_rotation_6d(values)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def test_rotation_matrices_are_bit_identical_to_the_geometry_package() -> None:
    rng = np.random.default_rng(2)
    top_down = np.array([1.0, 0.0, 0.0, 0.0, -1.0, 0.0])
    policy_like = (top_down + rng.normal(0, 0.05, (1500, 6))).astype(np.float32)
    cases = [
        *rng.normal(size=(1500, 6)),
        *policy_like.astype(np.float64),
        *rng.integers(-2, 3, (300, 6)).astype(np.float64),
        top_down,
        np.array([0.0, -0.0, 1.0, -0.0, 1.0, 0.0]),
        np.array([1e-200, 0.0, 0.0, 0.0, 1.0, 0.0]),  # outside the exact range: torch path
    ]
    for values in cases:
        if np.linalg.norm(values[:3]) == 0:
            continue
        expected = rotation_6d_to_matrix(values, check=False)
        assert _same_bits(rotation_6d_matrix(values), expected), values
