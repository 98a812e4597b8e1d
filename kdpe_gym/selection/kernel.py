"""The manifold-aware kernel of KDPE and the kernel density estimate built on it.

Thesis eq. 8.3–8.6: for actions a = [t; R; g] (position, rotation, gripper),

    k(a_i, a_j) = (2π)^{-d/2} |H|^{-1/2}
                  exp(-½ (‖t_i − t_j‖²/σ_pos² + θ_ij²/σ_rot² + (g_i − g_j)²/σ_grip²)),

with H = diag(σ_pos² I3, σ_rot² I3, σ_grip²), d = 7 the tangent dimension and
θ_ij = ‖log(R_jᵀ R_i)^∨‖ the geodesic angle. Several arms multiply their kernels. The density of
a population is ρ_i = 1/N Σ_j k(a_i, a_j), the sum including the sample itself.

Everything is computed in float64 on the input's device, in log space (so no density
underflows to zero), and in row chunks so memory stays bounded for large populations.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import torch

from kdpe_gym.selection.layout import ActionLayout, ArmPose

ArrayLike = np.ndarray | torch.Tensor

# Bytes of float64 temporaries allowed per chunk of kernel rows.
_CHUNK_BUDGET_BYTES = 64 * 2**20
_BYTES_PER_PAIR = 8 * 12


@dataclass(frozen=True)
class Bandwidths:
    """Kernel bandwidths (standard deviations): metres, radians, gripper units.

    The defaults are the thesis' (Table 8.4); the official code writes them as
    ``[bw, 5·bw, 20·bw]`` with ``bw = 0.05``.
    """

    pos: float = 0.05
    rot: float = 0.25
    grip: float = 1.0

    def __post_init__(self) -> None:
        for name in ("pos", "rot", "grip"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(
                    f"bandwidth {name} must be a positive finite number, got {value!r}"
                )

    def log_normalizer(self, layout: ActionLayout) -> float:
        """log of (2π)^{-d/2} |H|^{-1/2} for the product kernel of ``layout``."""
        total = 0.0
        for arm in layout.arms:
            total -= 0.5 * arm.tangent_dim * math.log(2 * math.pi)
            total -= 3 * math.log(self.pos) + 3 * math.log(self.rot)
            if arm.gripper is not None:
                total -= math.log(self.grip)
        return total


def as_float64_tensor(
    x: ArrayLike, name: str
) -> tuple[torch.Tensor, Callable[[torch.Tensor], ArrayLike]]:
    """``x`` as a float64 tensor on its own device, and the function that converts results back
    to ``x``'s kind (numpy arrays come back as numpy, tensors stay on their device).

    Raises ``ValueError`` for non-numeric input and for NaN or infinite entries.
    """
    if isinstance(x, torch.Tensor):
        t = x.detach()
        back: Callable[[torch.Tensor], ArrayLike] = lambda out: out  # noqa: E731
    elif isinstance(x, np.ndarray):
        if not (np.issubdtype(x.dtype, np.floating) or np.issubdtype(x.dtype, np.integer)):
            raise ValueError(f"{name} must hold numbers, got dtype {x.dtype}")
        t = torch.from_numpy(np.ascontiguousarray(x))
        back = lambda out: out.cpu().numpy()  # noqa: E731
    else:
        raise TypeError(f"{name} must be a numpy array or a torch tensor, got {type(x).__name__}")
    if t.is_complex() or t.dtype == torch.bool:
        raise ValueError(f"{name} must hold real numbers, got dtype {t.dtype}")
    t = t.to(torch.float64)
    finite = torch.isfinite(t)
    if not bool(finite.all()):
        where = tuple(int(i) for i in torch.nonzero(~finite)[0].tolist())
        raise ValueError(f"{name} contains NaN or infinite values (first at index {where})")
    return t, back


def pairwise_exponent(a: list[ArmPose], b: list[ArmPose], bandwidths: Bandwidths) -> torch.Tensor:
    """−½ Δᵀ H⁻¹ Δ for every pair: arm poses (..., N, ·) and (..., M, ·) → (..., N, M)."""
    total = None
    for pa, pb in zip(a, b, strict=True):
        # ‖t_i − t_j‖² = ‖t_i‖² + ‖t_j‖² − 2 t_i·t_j: one matrix product instead of an
        # (N, M, 3) difference tensor. In float64 the cancellation error (~1e-16 ‖t‖²) is
        # negligible against σ_pos².
        sq_a = (pa.position * pa.position).sum(-1, keepdim=True)
        sq_b = (pb.position * pb.position).sum(-1, keepdim=True).transpose(-1, -2)
        cross = pa.position @ pb.position.transpose(-1, -2)
        quad = (sq_a + sq_b - 2.0 * cross).clamp_min(0.0) / bandwidths.pos**2
        # tr(R_jᵀ R_i) is the Frobenius inner product of the two matrices.
        ra = pa.rotation.flatten(-2)
        rb = pb.rotation.flatten(-2)
        cos = ((ra @ rb.transpose(-1, -2)) - 1.0) * 0.5
        theta = torch.arccos(cos.clamp(-1.0, 1.0))
        quad = quad + theta * theta / bandwidths.rot**2
        if pa.gripper is not None and pb.gripper is not None:
            dg = pa.gripper - pb.gripper.transpose(-1, -2)
            quad = quad + dg * dg / bandwidths.grip**2
        total = quad if total is None else total + quad
    assert total is not None
    return -0.5 * total


def row_chunks(n_rows: int, n_cols: int, per_pair_factor: int = 1) -> Iterator[slice]:
    """Slices of at most as many rows as fit the memory budget against ``n_cols`` columns."""
    per_row = max(1, n_cols * per_pair_factor * _BYTES_PER_PAIR)
    size = max(1, _CHUNK_BUDGET_BYTES // per_row)
    for start in range(0, n_rows, size):
        yield slice(start, min(start + size, n_rows))


def _slice_rows(poses: list[ArmPose], rows: slice) -> list[ArmPose]:
    return [
        ArmPose(
            p.position[..., rows, :],
            p.rotation[..., rows, :, :],
            None if p.gripper is None else p.gripper[..., rows, :],
        )
        for p in poses
    ]


def _as_actions(x: ArrayLike, layout: ActionLayout, name: str, min_ndim: int = 2):
    t, back = as_float64_tensor(x, name)
    if t.ndim < min_ndim:
        raise ValueError(f"{name} must have shape (..., N, D), got {tuple(t.shape)}")
    layout.check_dim(t.shape[-1])
    return t, back


def log_kernel(
    a: ArrayLike,
    b: ArrayLike,
    layout: ActionLayout | None = None,
    bandwidths: Bandwidths | None = None,
) -> ArrayLike:
    """log k(a_i, b_j) for every pair: (..., N, D) and (..., M, D) → (..., N, M), float64.

    Batch dimensions broadcast. Numpy in, numpy out; tensors stay on their device.
    """
    layout = layout or ActionLayout()
    bandwidths = bandwidths or Bandwidths()
    ta, back = _as_actions(a, layout, "a", min_ndim=2)
    tb, _ = _as_actions(b, layout, "b", min_ndim=2)
    tb = tb.to(ta.device)
    pa, pb = layout.split(ta), layout.split(tb)
    log_norm = bandwidths.log_normalizer(layout)
    parts = [
        pairwise_exponent(_slice_rows(pa, rows), pb, bandwidths) + log_norm
        for rows in row_chunks(ta.shape[-2], tb.shape[-2])
    ]
    return back(torch.cat(parts, dim=-2))


def log_density_tensor(
    actions: torch.Tensor, layout: ActionLayout, bandwidths: Bandwidths
) -> torch.Tensor:
    """log ρ_i for float64 actions (..., N, D) already validated: the core of :func:`density`."""
    poses = layout.split(actions)
    n = actions.shape[-2]
    offset = bandwidths.log_normalizer(layout) - math.log(n)
    parts = [
        torch.logsumexp(pairwise_exponent(_slice_rows(poses, rows), poses, bandwidths), dim=-1)
        for rows in row_chunks(n, n)
    ]
    return torch.cat(parts, dim=-1) + offset


def log_density(
    actions: ArrayLike, layout: ActionLayout | None = None, bandwidths: Bandwidths | None = None
) -> ArrayLike:
    """log ρ_i of every action of a population (..., N, D) → (..., N), float64."""
    layout = layout or ActionLayout()
    bandwidths = bandwidths or Bandwidths()
    t, back = _as_actions(actions, layout, "actions")
    return back(log_density_tensor(t, layout, bandwidths))


def density(
    actions: ArrayLike, layout: ActionLayout | None = None, bandwidths: Bandwidths | None = None
) -> ArrayLike:
    """ρ_i = 1/N Σ_j k(a_i, a_j) for a population (..., N, D) → (..., N), float64 (eq. 8.6)."""
    layout = layout or ActionLayout()
    bandwidths = bandwidths or Bandwidths()
    t, back = _as_actions(actions, layout, "actions")
    return back(torch.exp(log_density_tensor(t, layout, bandwidths)))
