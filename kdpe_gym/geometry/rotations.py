"""Batched rotation conversions for numpy arrays and torch tensors.

Every function takes numpy arrays or torch tensors of any leading batch shape and returns the
same kind, with the input's floating dtype and device preserved (integer input is promoted to
the default float: float64 for numpy, torch's default for tensors). The arithmetic is written
once, in torch; numpy input is viewed as a tensor without a copy.

Conventions
-----------
- Rotation 6D (``rot6d``): the first two **rows** of the rotation matrix, concatenated, as in
  Diffusion Policy and pytorch3d (``matrix_to_rotation_6d``); recovered by Gram–Schmidt.
- Quaternions: ``order="xyzw"`` (scalar last; robosuite, MuJoCo's Python bindings' ``mat2quat``
  in robosuite, scipy) is the default; ``order="wxyz"`` (scalar first; pytorch3d, MuJoCo's C
  API) is accepted everywhere. Quaternions returned by this module are canonical (w >= 0).
- Axis-angle (rotation vector): axis times angle, angle in [0, pi]; this is the SO(3)
  logarithm followed by the vee map, and ``so3_exp`` is its inverse.

The conversions stay accurate at angle 0 and at angle pi: the matrix-to-quaternion step uses
the largest-pivot (Shepperd) formula and the angle is taken with ``atan2``, never ``arccos``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, TypeVar

import numpy as np
import torch

Array = TypeVar("Array", np.ndarray, torch.Tensor)
QuaternionOrder = Literal["xyzw", "wxyz"]

_DEGENERATE_EPS = 1e-6


def _to_tensor(
    x: np.ndarray | torch.Tensor,
) -> tuple[torch.Tensor, Callable[[torch.Tensor], Array]]:
    """View ``x`` as a float tensor and return a function that converts results back."""
    if isinstance(x, torch.Tensor):
        t = x if x.is_floating_point() else x.to(torch.get_default_dtype())
        return t, lambda out: out
    if isinstance(x, np.ndarray | list | tuple | float | int):
        arr = np.asarray(x)
        if not np.issubdtype(arr.dtype, np.floating):
            arr = arr.astype(np.float64)
        return torch.from_numpy(np.ascontiguousarray(arr)), lambda out: out.numpy()
    raise TypeError(f"expected a numpy array or a torch tensor, got {type(x).__name__}")


def _check_last_dims(t: torch.Tensor, shape: tuple[int, ...], name: str) -> None:
    if tuple(t.shape[t.ndim - len(shape) :]) != shape or t.ndim < len(shape):
        want = "(..., " + ", ".join(str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {tuple(t.shape)}")


def _check_order(order: str) -> None:
    if order not in ("xyzw", "wxyz"):
        raise ValueError(f"quaternion order must be 'xyzw' or 'wxyz', got {order!r}")


# --------------------------------------------------------------------------- rotation 6D


def _rot6d_to_matrix(d6: torch.Tensor, check: bool) -> torch.Tensor:
    a1, a2 = d6[..., :3], d6[..., 3:]
    n1 = torch.linalg.vector_norm(a1, dim=-1, keepdim=True)
    b1 = a1 / n1.clamp_min(torch.finfo(d6.dtype).tiny)
    a2_orth = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    n2 = torch.linalg.vector_norm(a2_orth, dim=-1, keepdim=True)
    if check:
        scale = torch.maximum(n1, torch.linalg.vector_norm(a2, dim=-1, keepdim=True))
        bad = (n1 <= _DEGENERATE_EPS * scale.clamp_min(1.0)) | (n2 <= _DEGENERATE_EPS * scale)
        bad = bad | (scale == 0)
        if bool(bad.any()):
            where = tuple(int(i) for i in torch.nonzero(bad.squeeze(-1))[0].tolist())
            raise ValueError(
                "degenerate 6D rotation: its two 3-vectors are zero or parallel "
                f"(first at batch index {where}); a rot6d must hold two independent vectors"
            )
    b2 = a2_orth / n2.clamp_min(torch.finfo(d6.dtype).tiny)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-2)


def rotation_6d_to_matrix(d6: Array, *, check: bool = True) -> Array:
    """Rotation matrices (..., 3, 3) from 6D rotations (..., 6), Diffusion Policy convention.

    The two 3-vectors are the first two rows of the matrix; they are orthonormalised by
    Gram–Schmidt, so any pair of independent vectors maps to a valid rotation. With
    ``check=True`` a zero or parallel pair raises ``ValueError`` instead of returning garbage.
    """
    t, back = _to_tensor(d6)
    _check_last_dims(t, (6,), "a 6D rotation")
    return back(_rot6d_to_matrix(t, check))


def matrix_to_rotation_6d(matrix: Array) -> Array:
    """6D rotations (..., 6): the first two rows of each (..., 3, 3) matrix."""
    t, back = _to_tensor(matrix)
    _check_last_dims(t, (3, 3), "a rotation matrix")
    return back(t[..., :2, :].reshape(*t.shape[:-2], 6).clone())


# --------------------------------------------------------------------------- quaternions


def _quat_wxyz_to_matrix(q: torch.Tensor) -> torch.Tensor:
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    two = 2.0
    rows = (
        1 - two * (y * y + z * z),
        two * (x * y - z * w),
        two * (x * z + y * w),
        two * (x * y + z * w),
        1 - two * (x * x + z * z),
        two * (y * z - x * w),
        two * (x * z - y * w),
        two * (y * z + x * w),
        1 - two * (x * x + y * y),
    )
    return torch.stack(rows, dim=-1).reshape(*q.shape[:-1], 3, 3)


def _matrix_to_quat_wxyz(m: torch.Tensor) -> torch.Tensor:
    """Shepperd's method: pick the largest of the four pivots for every matrix."""
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # 4*w^2, 4*x^2, 4*y^2, 4*z^2
    pivots = torch.stack(
        (
            1 + m00 + m11 + m22,
            1 + m00 - m11 - m22,
            1 - m00 + m11 - m22,
            1 - m00 - m11 + m22,
        ),
        dim=-1,
    )
    # Each row: the quaternion (w, x, y, z) scaled by 4 * (its pivot component).
    candidates = torch.stack(
        (
            torch.stack((pivots[..., 0], m21 - m12, m02 - m20, m10 - m01), dim=-1),
            torch.stack((m21 - m12, pivots[..., 1], m01 + m10, m02 + m20), dim=-1),
            torch.stack((m02 - m20, m01 + m10, pivots[..., 2], m12 + m21), dim=-1),
            torch.stack((m10 - m01, m02 + m20, m12 + m21, pivots[..., 3]), dim=-1),
        ),
        dim=-2,
    )
    best = pivots.argmax(dim=-1)
    q = torch.gather(candidates, -2, best[..., None, None].expand(*best.shape, 1, 4))[..., 0, :]
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    return _canonical_wxyz(q)


def _canonical_wxyz(q: torch.Tensor) -> torch.Tensor:
    return torch.where(q[..., :1] < 0, -q, q)


def _to_wxyz(q: torch.Tensor, order: str) -> torch.Tensor:
    return q if order == "wxyz" else torch.roll(q, 1, dims=-1)


def _from_wxyz(q: torch.Tensor, order: str) -> torch.Tensor:
    return q if order == "wxyz" else torch.roll(q, -1, dims=-1)


def _check_quat_norm(q: torch.Tensor) -> None:
    norm = torch.linalg.vector_norm(q, dim=-1)
    bad = ~(norm > _DEGENERATE_EPS)
    if bool(bad.any()):
        where = tuple(int(i) for i in torch.nonzero(bad)[0].tolist())
        raise ValueError(f"zero-norm quaternion at batch index {where}: it is no rotation")


def quaternion_to_matrix(quaternion: Array, *, order: QuaternionOrder = "xyzw") -> Array:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4); the input is normalised first."""
    _check_order(order)
    t, back = _to_tensor(quaternion)
    _check_last_dims(t, (4,), "a quaternion")
    _check_quat_norm(t)
    return back(_quat_wxyz_to_matrix(_to_wxyz(t, order)))


def matrix_to_quaternion(matrix: Array, *, order: QuaternionOrder = "xyzw") -> Array:
    """Unit quaternions (..., 4) with w >= 0 from rotation matrices (..., 3, 3)."""
    _check_order(order)
    t, back = _to_tensor(matrix)
    _check_last_dims(t, (3, 3), "a rotation matrix")
    return back(_from_wxyz(_matrix_to_quat_wxyz(t), order))


def canonicalize_quaternion(
    quaternion: Array,
    *,
    order: QuaternionOrder = "xyzw",
    reference: Array | None = None,
) -> Array:
    """The same rotations as unit quaternions on one fixed hemisphere.

    ``q`` and ``-q`` are one rotation; robosuite returns either sign. A policy fed raw
    quaternions sees jumps where the sign flips, so observations are canonicalised. By default
    the hemisphere is w >= 0, which is continuous near the identity. For orientations that
    live far from the identity (a top-down gripper is a half-turn about x, w ≈ 0), pass the
    typical orientation as ``reference`` (same order): the sign is then chosen so that
    ``dot(q, reference) >= 0``, continuous everywhere except half a turn away from it.
    """
    _check_order(order)
    t, back = _to_tensor(quaternion)
    _check_last_dims(t, (4,), "a quaternion")
    _check_quat_norm(t)
    q = t / torch.linalg.vector_norm(t, dim=-1, keepdim=True)
    if reference is None:
        q = _from_wxyz(_canonical_wxyz(_to_wxyz(q, order)), order)
    else:
        ref, _ = _to_tensor(reference)
        _check_last_dims(ref, (4,), "a reference quaternion")
        dot = (q * ref.to(q.dtype)).sum(-1, keepdim=True)
        q = torch.where(dot < 0, -q, q)
    return back(q)


def _quat_wxyz_to_axis_angle(q: torch.Tensor) -> torch.Tensor:
    q = _canonical_wxyz(q)
    w, v = q[..., :1], q[..., 1:]
    sin_half = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(sin_half, w)
    # angle / sin(angle / 2); its limit at 0 is 2, reached by the series 2 + angle^2 / 12.
    small = sin_half < 1e-6
    safe = torch.where(small, torch.ones_like(sin_half), sin_half)
    scale = torch.where(small, 2.0 + angle * angle / 12.0, angle / safe)
    return v * scale


def _axis_angle_to_quat_wxyz(rotvec: torch.Tensor) -> torch.Tensor:
    angle = torch.linalg.vector_norm(rotvec, dim=-1, keepdim=True)
    half = 0.5 * angle
    small = angle < 1e-6
    safe = torch.where(small, torch.ones_like(angle), angle)
    # sin(angle / 2) / angle; its limit at 0 is 1/2 - angle^2 / 48.
    scale = torch.where(small, 0.5 - angle * angle / 48.0, torch.sin(half) / safe)
    return torch.cat((torch.cos(half), rotvec * scale), dim=-1)


def quaternion_to_axis_angle(quaternion: Array, *, order: QuaternionOrder = "xyzw") -> Array:
    """Rotation vectors (..., 3), angle in [0, pi], from quaternions (..., 4)."""
    _check_order(order)
    t, back = _to_tensor(quaternion)
    _check_last_dims(t, (4,), "a quaternion")
    _check_quat_norm(t)
    q = _to_wxyz(t, order)
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    return back(_quat_wxyz_to_axis_angle(q))


def axis_angle_to_quaternion(rotvec: Array, *, order: QuaternionOrder = "xyzw") -> Array:
    """Unit quaternions (..., 4) with w >= 0 from rotation vectors (..., 3)."""
    _check_order(order)
    t, back = _to_tensor(rotvec)
    _check_last_dims(t, (3,), "a rotation vector")
    return back(_from_wxyz(_canonical_wxyz(_axis_angle_to_quat_wxyz(t)), order))


def axis_angle_to_matrix(rotvec: Array) -> Array:
    """Rotation matrices (..., 3, 3) from rotation vectors (..., 3) (Rodrigues' formula)."""
    t, back = _to_tensor(rotvec)
    _check_last_dims(t, (3,), "a rotation vector")
    return back(_quat_wxyz_to_matrix(_axis_angle_to_quat_wxyz(t)))


def matrix_to_axis_angle(matrix: Array) -> Array:
    """Rotation vectors (..., 3), angle in [0, pi], from rotation matrices (..., 3, 3)."""
    t, back = _to_tensor(matrix)
    _check_last_dims(t, (3, 3), "a rotation matrix")
    return back(_quat_wxyz_to_axis_angle(_matrix_to_quat_wxyz(t)))


def so3_log(matrix: Array) -> Array:
    """The SO(3) logarithm followed by the vee map: log(R)^∨ in R^3, norm in [0, pi]."""
    return matrix_to_axis_angle(matrix)


def so3_exp(rotvec: Array) -> Array:
    """The SO(3) exponential of the hat of ``rotvec``: exp(ω^) for ω in R^3."""
    return axis_angle_to_matrix(rotvec)


def geodesic_angle(r1: Array, r2: Array) -> Array:
    """The angle in [0, pi] of the rotation taking ``r2`` to ``r1``: ||log(r2^T r1)^∨||.

    ``r1`` and ``r2`` are (..., 3, 3) matrices whose batch shapes broadcast.
    """
    t1, back = _to_tensor(r1)
    t2, _ = _to_tensor(r2)
    _check_last_dims(t1, (3, 3), "a rotation matrix")
    _check_last_dims(t2, (3, 3), "a rotation matrix")
    relative = t2.to(t1.dtype).transpose(-1, -2) @ t1
    q = _matrix_to_quat_wxyz(relative)
    sin_half = torch.linalg.vector_norm(q[..., 1:], dim=-1)
    return back(2.0 * torch.atan2(sin_half, q[..., 0].abs()))


__all__ = [
    "QuaternionOrder",
    "axis_angle_to_matrix",
    "axis_angle_to_quaternion",
    "canonicalize_quaternion",
    "geodesic_angle",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "matrix_to_rotation_6d",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rotation_6d_to_matrix",
    "so3_exp",
    "so3_log",
]
