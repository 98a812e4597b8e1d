"""Rotation conversions against scipy, round trips (hypothesis), and edge cases at 0 and pi."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from kdpe_gym.geometry import (
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    canonicalize_quaternion,
    geodesic_angle,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rotation_6d,
    quaternion_to_axis_angle,
    quaternion_to_matrix,
    rotation_6d_to_matrix,
    so3_exp,
    so3_log,
)

unit_vectors = arrays(np.float64, 3, elements=st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)
# Angles concentrated near the hard cases: 0 and pi.
angles = st.one_of(
    st.floats(0.0, np.pi),
    st.floats(np.pi - 1e-6, np.pi),
    st.floats(0.0, 1e-6),
)


def _rotvec(axis: np.ndarray, angle: float) -> np.ndarray:
    return axis / np.linalg.norm(axis) * angle


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> None:
    np.testing.assert_allclose(a, b, atol=atol)


@settings(max_examples=300, deadline=None)
@given(unit_vectors, angles)
def test_axis_angle_matrix_round_trip(axis, angle):
    rv = _rotvec(axis, angle)
    m = axis_angle_to_matrix(rv)
    _same_rotation(m, Rotation.from_rotvec(rv).as_matrix())
    back = matrix_to_axis_angle(m)
    # At exactly pi, v and -v are the same rotation: compare the matrices, and the angle.
    _same_rotation(axis_angle_to_matrix(back), m)
    assert abs(np.linalg.norm(back) - angle) < 1e-7
    if angle < np.pi - 1e-3:
        np.testing.assert_allclose(back, rv, atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(unit_vectors, angles, st.sampled_from(["xyzw", "wxyz"]))
def test_quaternion_matrix_round_trip(axis, angle, order):
    rv = _rotvec(axis, angle)
    q_xyzw = Rotation.from_rotvec(rv).as_quat()
    q = q_xyzw if order == "xyzw" else np.roll(q_xyzw, 1)
    m = quaternion_to_matrix(q, order=order)
    _same_rotation(m, Rotation.from_rotvec(rv).as_matrix())
    back = matrix_to_quaternion(m, order=order)
    w = back[3] if order == "xyzw" else back[0]
    assert w >= 0
    np.testing.assert_allclose(np.abs(back @ q), 1.0, atol=1e-9)
    _same_rotation(quaternion_to_matrix(back, order=order), m)
    _same_rotation(axis_angle_to_matrix(quaternion_to_axis_angle(q, order=order)), m)
    _same_rotation(quaternion_to_matrix(axis_angle_to_quaternion(rv, order=order), order=order), m)


@settings(max_examples=200, deadline=None)
@given(
    arrays(np.float64, 6, elements=st.floats(-10, 10)).filter(
        lambda v: (
            np.linalg.norm(v[:3]) > 1e-2
            and np.linalg.norm(np.cross(v[:3], v[3:])) > 1e-2 * np.linalg.norm(v[:3])
        )
    )
)
def test_rotation_6d_gram_schmidt(d6):
    m = rotation_6d_to_matrix(d6)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-9)
    # The first row is the normalised first vector (pytorch3d / Diffusion Policy convention).
    np.testing.assert_allclose(m[0], d6[:3] / np.linalg.norm(d6[:3]), atol=1e-9)
    # A valid rot6d of a rotation matrix maps back to the same matrix.
    np.testing.assert_allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(m)), m, atol=1e-9)


def test_rot6d_is_first_two_rows():
    m = Rotation.random(5, random_state=3).as_matrix()
    np.testing.assert_array_equal(matrix_to_rotation_6d(m), m[:, :2, :].reshape(5, 6))


def test_against_scipy_batched():
    r = Rotation.random(500, random_state=0)
    m = r.as_matrix()
    q = r.as_quat()
    q = np.where(q[:, 3:] < 0, -q, q)
    np.testing.assert_allclose(matrix_to_quaternion(m), q, atol=1e-12)
    np.testing.assert_allclose(so3_log(m), r.as_rotvec(), atol=1e-10)
    np.testing.assert_allclose(so3_exp(r.as_rotvec()), m, atol=1e-12)
    other = Rotation.random(500, random_state=1)
    expected = (other.inv() * r).magnitude()
    np.testing.assert_allclose(geodesic_angle(m, other.as_matrix()), expected, atol=1e-10)


def test_geodesic_angle_at_zero_and_pi():
    m = Rotation.random(3, random_state=4).as_matrix()
    np.testing.assert_allclose(geodesic_angle(m, m), 0.0, atol=1e-7)
    flip = Rotation.from_rotvec([np.pi, 0, 0]).as_matrix()
    np.testing.assert_allclose(geodesic_angle(m @ flip, m), np.pi, atol=1e-7)
    tiny = Rotation.from_rotvec([1e-9, 0, 0]).as_matrix()
    assert geodesic_angle(tiny, np.eye(3)) == pytest.approx(1e-9, rel=1e-3)


def test_batch_shapes_dtype_and_kind_preserved():
    m = torch.tensor(Rotation.random((6), random_state=0).as_matrix(), dtype=torch.float32)
    m = m.reshape(2, 3, 3, 3)
    for fn, shape in [
        (matrix_to_quaternion, (2, 3, 4)),
        (matrix_to_axis_angle, (2, 3, 3)),
        (matrix_to_rotation_6d, (2, 3, 6)),
    ]:
        out = fn(m)
        assert isinstance(out, torch.Tensor)
        assert out.dtype == torch.float32 and out.shape == shape and out.device == m.device
    out = rotation_6d_to_matrix(matrix_to_rotation_6d(m))
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, m, atol=1e-6, rtol=0)
    assert isinstance(matrix_to_quaternion(m.numpy()), np.ndarray)
    assert matrix_to_quaternion(m.numpy().astype(np.float32)).dtype == np.float32


def test_numpy_and_torch_agree():
    rv = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(
        axis_angle_to_matrix(torch.from_numpy(rv)).numpy(), axis_angle_to_matrix(rv)
    )


def test_canonicalize_quaternion_flips_sign():
    q = np.array([[0.1, 0.2, 0.3, -0.927], [0.0, 0.0, 0.0, 1.0]])
    out = canonicalize_quaternion(q)
    assert (out[:, 3] >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0)
    np.testing.assert_allclose(quaternion_to_matrix(out), quaternion_to_matrix(q), atol=1e-12)


@pytest.mark.parametrize(
    "d6",
    [np.zeros(6), np.array([1.0, 0, 0, 2.0, 0, 0]), np.array([0.0, 0, 0, 0, 1, 0])],
)
def test_degenerate_rot6d_raises(d6):
    with pytest.raises(ValueError, match="degenerate 6D rotation"):
        rotation_6d_to_matrix(d6)


def test_bad_shapes_and_orders_raise():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3, 3\)"):
        matrix_to_quaternion(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="quaternion order"):
        quaternion_to_matrix(np.array([0, 0, 0, 1.0]), order="zyxw")
    with pytest.raises(ValueError, match="zero-norm quaternion"):
        quaternion_to_matrix(np.zeros(4))


def test_canonicalize_quaternion_around_a_reference():
    # A top-down gripper twisting about z: w stays ≈ 0, so w >= 0 alone flips signs.
    ref = np.array([1.0, 0.0, 0.0, 0.0])
    rots = Rotation.from_rotvec(np.stack([np.zeros(9), np.zeros(9), np.linspace(-1, 1, 9)], 1))
    tilt = Rotation.from_rotvec([[0.0, 0.01 * (-1) ** i, 0.0] for i in range(9)])
    q = (rots * tilt * Rotation.from_rotvec([np.pi, 0, 0])).as_quat()
    q = q * np.where(np.arange(9) % 2, -1, 1)[:, None]  # arbitrary signs, as robosuite gives
    out = canonicalize_quaternion(q, reference=ref)
    assert (out @ ref >= 0).all()
    assert np.abs(np.diff(out, axis=0)).max() < 0.2
    np.testing.assert_allclose(quaternion_to_matrix(out), quaternion_to_matrix(q), atol=1e-12)
