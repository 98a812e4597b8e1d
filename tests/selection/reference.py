"""An independent, deliberately naive float64 implementation of KDPE's kernel (thesis eq. 8.3–8.5).

Loops over pairs, scipy for the rotations: slow, but written straight from the equations so
the vectorised implementation can be checked against it.
"""

import math

import numpy as np
from scipy.spatial.transform import Rotation


def _to_rotation(block: np.ndarray, repr_: str) -> Rotation:
    if repr_ == "rot6d":
        a1, a2 = block[:3], block[3:]
        b1 = a1 / np.linalg.norm(a1)
        b2 = a2 - b1 * (b1 @ a2)
        b2 /= np.linalg.norm(b2)
        return Rotation.from_matrix(np.stack([b1, b2, np.cross(b1, b2)]))
    if repr_ == "quat_xyzw":
        return Rotation.from_quat(block)
    if repr_ == "quat_wxyz":
        return Rotation.from_quat(np.roll(block, -1))
    return Rotation.from_rotvec(block)


def kernel(a, b, arms, sp=0.05, sr=0.25, sg=1.0):
    """k(a, b) for one pair; ``arms`` is a list of (pos, rot, repr, grip-or-None)."""
    value = 1.0
    for pos, rot, repr_, grip in arms:
        size = {"rot6d": 6, "quat_xyzw": 4, "quat_wxyz": 4, "axis_angle": 3}[repr_]
        ra = _to_rotation(a[rot : rot + size], repr_)
        rb = _to_rotation(b[rot : rot + size], repr_)
        theta = (rb.inv() * ra).magnitude()
        q = np.sum((a[pos : pos + 3] - b[pos : pos + 3]) ** 2) / sp**2 + theta**2 / sr**2
        d = 6
        det = sp**6 * sr**6
        if grip is not None:
            q += (a[grip] - b[grip]) ** 2 / sg**2
            d += 1
            det *= sg**2
        value *= math.exp(-0.5 * q) / math.sqrt((2 * math.pi) ** d * det)
    return value


def density(actions, arms, **bw):
    n = len(actions)
    return np.array([sum(kernel(x, y, arms, **bw) for y in actions) / n for x in actions])


def trajectory_log_density(population, arms, **bw):
    """log p(a_1..a_T) of every trajectory of an (N, T, D) population, eq. 8.7–8.10."""
    n, steps, _ = population.shape
    k = np.array(
        [
            [
                [kernel(population[i, t], population[j, t], arms, **bw) for j in range(n)]
                for i in range(n)
            ]
            for t in range(steps)
        ]
    )  # (T, N, N)
    out = np.log(k[0].sum(1) / n)
    for t in range(1, steps):
        g = (k[t - 1] * k[t]).sum(1) / n
        h = k[t - 1].sum(1) / n
        out += np.log(g) - np.log(h)
    return out
