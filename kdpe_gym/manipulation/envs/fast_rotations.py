"""The two rotation helpers the env runs at every step, in plain numpy.

:mod:`kdpe_gym.geometry.rotations` works on batches of numpy arrays or torch tensors through
torch; for one quaternion or one 6D rotation per step its conversions and checks cost about
100 µs per call, a few percent of robosuite's own step. These are the per-step versions:

- :func:`unit_quaternion_on_hemisphere` gives bit for bit the result of
  ``canonicalize_quaternion`` for float64 input (tested on random quaternions): the norm and
  the dot product are summed in the same order as torch does for four entries;
- :func:`rotation_6d_matrix` gives bit for bit the float64 result of
  ``rotation_6d_to_matrix`` on this machine's torch (tested on random, near-degenerate,
  top-down and float32-rounded inputs), so commanded poses, and with them the whole
  simulation, are unchanged. torch's CPU kernels use fused multiply-adds in the 3-vector norm
  (``x2² + (x1² + x0²)``, each step one rounding) and in the cross product
  (``fma(a1, b2, -(a2 b1))``); numpy has no FMA, so each one is computed exactly (Dekker's
  product splitting gives ``a·b`` as two doubles, :func:`math.fsum` rounds the exact sum once);
- :func:`check_rotation_6d` is the degeneracy test of ``rotation_6d_to_matrix(check=True)``.

No library offers these: they exist only to keep torch's dispatch (tens of microseconds per
call, more with the caches cold after a MuJoCo step) out of the control loop.
"""

from __future__ import annotations

import math

import numpy as np

_SPLITTER = 134217729.0  # 2**27 + 1: Veltkamp's split of a double into two 26-bit halves
_TINY = float(np.finfo(np.float64).tiny)
_SAFE = (1e-140, 1e140)
"""Magnitudes inside which the product splitting is exact (no overflow, no subnormals)."""


def _fma(a: float, b: float, c: float) -> float:
    """``a * b + c`` with one rounding, as a hardware fused multiply-add."""
    product = a * b
    big = _SPLITTER * a
    a_hi = big - (big - a)
    a_lo = a - a_hi
    big = _SPLITTER * b
    b_hi = big - (big - b)
    b_lo = b - b_hi
    error = ((a_hi * b_hi - product) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    result = math.fsum((product, error, c))
    if result == 0.0:
        # IEEE signs of an exact zero: -0 only for (-0) + (-0); fsum always answers +0.
        return product + c if error == 0.0 else 0.0
    return result


def _norm3(x0: float, x1: float, x2: float) -> float:
    return math.sqrt(_fma(x2, x2, _fma(x1, x1, x0 * x0)))


def rotation_6d_matrix(rot6d: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of one float64 6D rotation (first two rows, Gram–Schmidt),
    equal bit for bit to ``kdpe_gym.geometry.rotation_6d_to_matrix(rot6d, check=False)``.

    Inputs with entries outside the range where the exact products hold (|x| beyond 1e140 or
    below 1e-140, zeros excepted) go through the geometry package itself.
    """
    values = [float(v) for v in rot6d]
    if any(v != 0.0 and not _SAFE[0] < abs(v) < _SAFE[1] for v in values):
        from kdpe_gym.geometry.rotations import rotation_6d_to_matrix

        return rotation_6d_to_matrix(np.asarray(rot6d, dtype=np.float64), check=False)
    a0, a1, a2, c0, c1, c2 = values
    n1 = max(_norm3(a0, a1, a2), _TINY)
    b0, b1, b2 = a0 / n1, a1 / n1, a2 / n1
    dot = b0 * c0 + b1 * c1 + b2 * c2
    o0, o1, o2 = c0 - dot * b0, c1 - dot * b1, c2 - dot * b2
    n2 = max(_norm3(o0, o1, o2), _TINY)
    d0, d1, d2 = o0 / n2, o1 / n2, o2 / n2
    return np.array(
        [
            [b0, b1, b2],
            [d0, d1, d2],
            [
                _fma(b1, d2, -(b2 * d1)),
                _fma(b2, d0, -(b0 * d2)),
                _fma(b0, d1, -(b1 * d0)),
            ],
        ]
    )


DEGENERATE_EPS = 1e-6
"""Relative size below which a vector counts as zero (the geometry package's threshold)."""


def unit_quaternion_on_hemisphere(
    quaternion: np.ndarray, reference: np.ndarray | None = None
) -> np.ndarray:
    """Unit quaternions (..., 4), xyzw, on the hemisphere ``w >= 0`` or, with ``reference``
    (4,), on the one where ``dot(q, reference) >= 0``.

    Raises:
        ValueError: a quaternion of (near) zero norm.
    """
    q = np.asarray(quaternion)
    if not np.issubdtype(q.dtype, np.floating):
        q = q.astype(np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    norm = np.sqrt(x * x + y * y + z * z + w * w)[..., None]
    if not np.all(norm > DEGENERATE_EPS):
        raise ValueError("zero-norm quaternion: it is no rotation")
    unit = q / norm
    if reference is None:
        side = unit[..., 3:4]
    else:
        r = np.asarray(reference, dtype=unit.dtype)
        side = (
            unit[..., 0] * r[0] + unit[..., 1] * r[1] + unit[..., 2] * r[2] + unit[..., 3] * r[3]
        )[..., None]
    return np.where(side < 0, -unit, unit)


def check_rotation_6d(rot6d: np.ndarray) -> None:
    """Raise ``ValueError`` unless the two 3-vectors of ``rot6d`` (6,) are independent.

    The same test as ``rotation_6d_to_matrix(check=True)``: the first vector, or the second
    one's part orthogonal to it, is shorter than ``DEGENERATE_EPS`` times the longer input.
    """
    a1, a2 = rot6d[:3], rot6d[3:6]
    n1 = float(np.sqrt(a1 @ a1))
    scale = max(n1, float(np.sqrt(a2 @ a2)))
    if scale == 0.0 or n1 <= DEGENERATE_EPS * max(scale, 1.0):
        raise ValueError(_DEGENERATE_MESSAGE)
    b1 = a1 / n1
    orthogonal = a2 - (b1 @ a2) * b1
    if float(np.sqrt(orthogonal @ orthogonal)) <= DEGENERATE_EPS * scale:
        raise ValueError(_DEGENERATE_MESSAGE)


_DEGENERATE_MESSAGE = (
    "degenerate 6D rotation: its two 3-vectors are zero or parallel; a rot6d must hold two "
    "independent vectors"
)
