"""A GPD-style antipodal grasp planner in numpy/scipy (after atenpas/gpd's candidate search).

GPD (ten Pas et al., IJRR 2017; github.com/atenpas/gpd, C++ with PCL) samples grasp candidates
on a point cloud with a hand model and labels them antipodal; it has no maintained Python port.
:func:`plan_grasps` follows its algorithm and defaults:

1. **Voxel grid**, 3 mm (:attr:`PlannerConfig.voxel_size`): the cloud's points are averaged per
   occupied voxel; non-finite points are dropped first.
2. **Normals** by PCA over a 3 cm radius (the smallest eigenvector of the neighbourhood's
   covariance), flipped toward the camera (``viewpoint``); without a viewpoint (a complete or
   completed cloud) they are flipped away from the cloud's centroid and the hand is tried from
   both sides of every sample (a wrongly oriented normal then only wastes candidates).
3. **Samples**: :attr:`PlannerConfig.num_samples` voxels drawn uniformly (seeded).
4. **Local frame** of each sample from the normals within 1 cm: the dominant direction of
   ``Σ n nᵀ`` is the (averaged) normal, the least one the curvature axis, their cross product
   the binormal.
5. **Hand orientations**: 8 rotations over [−π/2, π/2) about the curvature axis. The hand's
   approach is the rotated −normal, its closing axis the rotated binormal, its hand axis the
   curvature axis (hand frame: x approach, y closing, z = x × y).
6. **Finger placements**: 10 offsets of the hand along the closing axis that keep the sample
   between the fingers. For each, the hand is **deepened in 5 mm steps** from a 1 cm bite: its
   fingertips move forward while no point lies in the fingers' or the palm's path (the swept
   volume of the straight approach) and the fingers, the palm and the pre-grasp pose stay above
   the table plane with a 5 mm margin, down to the fingers' full length.
   A placement is kept when the **closing region** (the box between the fingers) holds points;
   among the kept ones the middle placement is chosen (GPD's choice), then the hand is
   re-centred on the points in its closing region and opened to their extent plus 1.5 cm a side
   (at most the aperture: 85 mm on the 2F-85); it is re-checked with the distance the pads
   advance while closing from that opening to the points (up to 1.2 cm on the 2F-85, none on
   the Panda hand), and falls back to the fully open hand at
   the chosen placement when the narrowed one fails. On a partial cloud (a ``viewpoint`` is
   given) the fully open hand (GPD's) comes first, re-centred, then at the placement, then the
   narrowed one: the hidden side of the object may reach beyond the visible points.
7. **Antipodal label** with a 20° friction cone: the points of the closing region within 5 mm
   of its two extreme sides (disjoint bands, at most a third of the region's extent each; a
   region thinner than two voxels has no sides) whose normal is within 20° of the closing axis
   are viable contacts;
   ≥ 6 on both sides = antipodal (2), on one side = half (1), else 0. (The test ignores the
   normals' sign, which on a completed cloud is not trustworthy.)
8. **Score** (documented in :class:`PlannerConfig`), higher is better:
   ``2·[antipodal] + w_antipodal·quality + w_centre·centring + w_gravity·max(0, −approach_z)
   + w_depth·depth + w_clearance·clearance`` (weights 1, 0.5, 0.5, 0.25, 0.5): quality is the
   fraction of viable points among the side bands (mean of both sides), centring
   ``1 − min(1, d / 5 cm)`` with ``d`` the distance from the grasp centre to the cloud's
   centroid, depth the fingertips' depth as a fraction of the finger length, clearance
   ``min(1, (aperture − extent) / 20 mm)`` for the closing region's extent (room for error).
9. **Ranking**: candidates whose fingertips reach at least
   :attr:`PlannerConfig.min_depth` (half the finger, past the initial bite) come first, by
   score; shallower ones follow, by score, so an object too low for a deeper bite still gets a
   plan. A shallow bite holds the object with the fingertips only, and on a partial view its
   fingers pass closest to the side the camera does not see: without this rule the partial
   view's first choice on an upright box is a tilted pinch of the near top edge (depth 0.15)
   whose far finger runs into the box's unseen face. GPD ranks with a learned classifier
   instead; this package has no trained one, and the rule is its stated replacement.

Hand: :attr:`PlannerConfig.hand`, a :class:`~kdpe_gym.grasping.gripper.Hand` — its
boxes (``hand.geometry``) and how far its pads advance while closing (``hand.kinematics``).
The default is the Robotiq 2F-85 (:data:`~kdpe_gym.grasping.gripper.ROBOTIQ_85`; GPD
parameters: finger width 0.012, outer diameter 0.109, hand depth 0.045, hand height 0.022 m;
palm 0.145 × 0.075 m behind the fingers); the Panda hand
(:data:`~kdpe_gym.grasping.gripper.PANDA`) has its own numbers (see
:data:`~kdpe_gym.grasping.gripper.PANDA_GEOMETRY`). The agents take the hand from the env
they act in, so their plans fit it.

Candidates (:class:`GraspCandidate`) carry the grasp (centre, rotation, width and the env's
10-D action), the score and its parts, and ``closing_indices``: the indices of the **input**
cloud's points inside the closing region (before voxelisation), for re-scoring by per-point
confidence. Bad input: a cloud that is not (N, 3) raises :class:`PlannerInputError`; a cloud
with fewer than :attr:`PlannerConfig.min_points` finite points returns no candidates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from kdpe_gym.grasping.gripper import ROBOTIQ_85, Hand, HandGeometry

PREGRASP_DISTANCE = 0.10
"""The env's pre-grasp offset (metres); the table check covers the hand there too."""


class PlannerInputError(ValueError):
    """The cloud given to the planner is not an (N, 3) array."""


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's parameters (GPD's defaults where GPD has one).

    Attributes:
        voxel_size: voxel grid side (GPD: 0.003 m).
        normal_radius: PCA radius of the normals (GPD: 0.03 m).
        frame_radius: neighbourhood of the local frames (GPD: 0.01 m).
        num_samples: samples drawn from the voxelised cloud.
        num_orientations: hand rotations about the curvature axis (GPD: 8).
        num_finger_placements: offsets along the closing axis (GPD: 10).
        deepen_step: deepening step (GPD: 0.005 m).
        init_bite: minimum depth of the fingertips past the sample (GPD: 0.01 m).
        friction_cone: friction cone half-angle, degrees (GPD: 20).
        min_viable: viable contacts needed on each side (GPD: 6).
        contact_band: how far from a side's extreme point contacts count (metres).
        width_clearance: opening beyond the closing region's extent, per side (metres).
        open_fully: prefer the fully open hand (GPD's) over the narrowed one; ``None``: only
            for partial clouds (a ``viewpoint`` is given), whose hidden side may be wider
            than the visible points.
        table_margin: clearance kept above the table plane (metres).
        min_points: fewer finite input points → no candidates.
        max_candidates: at most this many candidates are returned (best first).
        w_antipodal, w_centre, w_gravity, w_depth, w_clearance: score weights.
        min_depth: candidates whose ``depth`` (the fingertips' depth past the initial bite, as
            a fraction of the rest of the finger) is at least this rank before all shallower
            ones; 0 ranks by score alone.
        hand: the hand planned for (its geometry and pad kinematics; the 2F-85 by default).
    """

    voxel_size: float = 0.003
    normal_radius: float = 0.03
    frame_radius: float = 0.01
    num_samples: int = 200
    num_orientations: int = 8
    num_finger_placements: int = 10
    deepen_step: float = 0.005
    init_bite: float = 0.01
    friction_cone: float = 20.0
    min_viable: int = 6
    contact_band: float = 0.005
    width_clearance: float = 0.015
    open_fully: bool | None = None
    table_margin: float = 0.005
    min_points: int = 30
    max_candidates: int = 100
    w_antipodal: float = 1.0
    w_centre: float = 0.5
    w_gravity: float = 0.5
    w_depth: float = 0.25
    w_clearance: float = 0.5
    min_depth: float = 0.5
    hand: Hand = field(default_factory=lambda: ROBOTIQ_85)


@dataclass(frozen=True)
class GraspCandidate:
    """One grasp the planner proposes.

    Attributes:
        centre: (3,) grasp centre, world frame (midpoint of the pads at ``width``).
        rotation: (3, 3) world-from-hand rotation; columns approach, closing axis, hand axis.
        width: opening before closing (metres).
        score: the ranking score (see the module docstring).
        antipodal: 2 (both sides viable), 1 (one side), 0.
        quality: fraction of viable contacts in the side bands (0 … 1).
        centring: 1 − min(1, distance to the cloud centroid / 5 cm).
        depth: fingertip depth past the sample, as a fraction of the finger length.
        num_viable: (left, right) viable contact counts.
        closing_indices: indices of the input cloud's points inside the closing region.
        sample: the voxel sample the candidate grew from.
    """

    centre: np.ndarray
    rotation: np.ndarray
    width: float
    score: float
    antipodal: int
    quality: float
    centring: float
    depth: float
    num_viable: tuple[int, int]
    closing_indices: np.ndarray
    sample: np.ndarray

    @property
    def approach(self) -> np.ndarray:
        """The approach axis (hand x), world frame."""
        return self.rotation[:, 0]

    @property
    def closing_axis(self) -> np.ndarray:
        """The closing axis (hand y), world frame."""
        return self.rotation[:, 1]

    @property
    def pose(self) -> np.ndarray:
        """4×4 world-from-hand transform (origin at the grasp centre)."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.centre
        return out

    def action(self) -> np.ndarray:
        """The env's 10-D action: centre | first two rows of the rotation | width (float32)."""
        r = self.rotation
        return np.concatenate([self.centre, r[0], r[1], [self.width]]).astype(np.float32)


@dataclass(frozen=True)
class _Cloud:
    points: np.ndarray  # voxel centres (V, 3)
    normals: np.ndarray  # (V, 3)
    inverse: np.ndarray  # input point -> voxel (over finite points)
    finite_index: np.ndarray  # finite input points' indices
    tree: cKDTree


def voxelize(points: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """(voxel means (V, 3), voxel of each point (N,)) of a cloud on a ``size`` grid."""
    keys = np.floor(points / size).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(first)  # voxels in order of first appearance: independent of offsets
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    inverse = rank[inverse]
    count = np.bincount(inverse)
    means = np.stack([np.bincount(inverse, weights=points[:, i]) for i in range(3)], 1)
    return means / count[:, None], inverse


def estimate_normals(
    points: np.ndarray,
    radius: float,
    tree: cKDTree | None = None,
    viewpoint: np.ndarray | None = None,
) -> np.ndarray:
    """Unit normals (N, 3) by PCA over ``radius``; flipped toward ``viewpoint`` or, without one,
    away from the centroid."""
    tree = tree or cKDTree(points)
    pairs = tree.sparse_distance_matrix(tree, radius, output_type="ndarray")
    i, j = pairs["i"], pairs["j"]
    n = len(points)
    count = np.bincount(i, minlength=n).astype(np.float64)
    count = np.maximum(count, 1.0)
    pj = points[j]
    mean = np.stack([np.bincount(i, weights=pj[:, a], minlength=n) for a in range(3)], 1)
    mean /= count[:, None]
    second = np.empty((n, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            s = np.bincount(i, weights=pj[:, a] * pj[:, b], minlength=n) / count
            second[:, a, b] = second[:, b, a] = s
    cov = second - mean[:, :, None] * mean[:, None, :]
    _, vecs = np.linalg.eigh(cov)
    normals = vecs[:, :, 0]
    if viewpoint is not None:
        toward = np.asarray(viewpoint, dtype=np.float64) - points
    else:
        toward = points - points.mean(axis=0)
    flip = np.einsum("ij,ij->i", normals, toward) < 0
    normals[flip] *= -1
    return normals


def _prepare(
    points: np.ndarray, config: PlannerConfig, viewpoint: np.ndarray | None
) -> _Cloud | None:
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise PlannerInputError(f"the planner needs an (N, 3) point cloud, got shape {arr.shape}")
    arr = arr.astype(np.float64)
    finite = np.flatnonzero(np.all(np.isfinite(arr), axis=1))
    if len(finite) < config.min_points:
        return None
    pts = arr[finite]
    vox, inverse = voxelize(pts, config.voxel_size)
    if len(vox) < config.min_points:
        return None
    tree = cKDTree(vox)
    normals = estimate_normals(vox, config.normal_radius, tree, viewpoint)
    return _Cloud(vox, normals, inverse, finite, tree)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors (last axis): the same products and differences, without its
    per-call overhead (it runs for every sample)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


FLAT_PATCH = 1e-6
"""A neighbourhood whose normals' scatter has its two smallest eigenvalues closer than this
(relative to the largest) is flat: its curvature axis is undefined (:func:`_local_frames`)."""


def _local_frames(
    cloud: _Cloud, samples: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """(frames (F, 3, 3), sample of each frame (F,)): columns (normal, binormal, curvature
    axis), one frame per sample, two on flat patches.

    On a flat patch the normals' scatter has a double smallest eigenvalue, so its eigenvector
    (GPD's curvature axis) is whatever the last bits of the arithmetic make it, and with it the
    closing direction of every hand rotation: one CPU would close across a box's top face
    along x, another along y. There the axis is taken from the world instead (the vertical
    projected onto the patch, or x where the patch is level) and a second frame turned 90°
    about the normal covers the other closing direction."""
    neighbours = cloud.tree.query_ball_point(cloud.points[samples], radius)
    frames: list[np.ndarray] = []
    owners: list[int] = []
    for k, (s, nb) in enumerate(zip(samples, neighbours, strict=True)):
        nrm = cloud.normals[nb]
        vals, vecs = np.linalg.eigh(nrm.T @ nrm)
        normal, axis = vecs[:, 2], vecs[:, 0]
        if normal @ cloud.normals[s] < 0:
            normal = -normal
        flat = vals[1] - vals[0] < FLAT_PATCH * max(vals[2], 1e-300)
        if flat:
            world = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
            axis = world - (world @ normal) * normal
        axes = [axis, _cross(normal, axis)] if flat else [axis]
        for axis in axes:
            binormal = _cross(axis, normal)
            binormal /= np.linalg.norm(binormal)
            frames.append(np.stack([normal, binormal, _cross(normal, binormal)], axis=1))
            owners.append(k)
    return np.asarray(frames).reshape(-1, 3, 3), np.asarray(owners, dtype=np.int64)


def _turns(count: int) -> tuple[np.ndarray, np.ndarray]:
    """(cos, sin), each (count, 1), of the hand orientations' angles over [−π/2, π/2)."""
    angles = np.linspace(-np.pi / 2, np.pi / 2, count, endpoint=False)[:, None]
    return np.cos(angles), np.sin(angles)


def _hand_rotations(
    frame: np.ndarray, turns: tuple[np.ndarray, np.ndarray], both_sides: bool
) -> np.ndarray:
    """(R, 3, 3) world-from-hand rotations of one sample (columns approach, closing, z) at the
    angles whose (cos, sin) are ``turns`` (:func:`_turns`)."""
    normal, binormal = frame[:, 0], frame[:, 1]
    cos, sin = turns
    n_rot = cos * normal + sin * binormal
    closing = -sin * normal + cos * binormal
    approach = -n_rot
    if both_sides:
        approach = np.concatenate([approach, n_rot])
        closing = np.concatenate([closing, closing])
    z = _cross(approach, closing)
    return np.stack([approach, closing, z], axis=2)


def _table_bounds(
    rots: np.ndarray,
    sample: np.ndarray,
    offsets: np.ndarray,
    width: float,
    hand: HandGeometry,
    table_z: float,
    margin: float,
    advance: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per rotation and placement (R, P): (lowest, highest) fingertip position x_t keeping every
    corner of the fingers and the palm above the table plane (plus ``margin``), at the grasp
    pose (fingertips ``advance`` further, as the pads move when closing) and at the pre-grasp
    pose; empty when lowest > highest."""
    r20, r21, r22 = (rots[:, 2, k][:, None] for k in range(3))
    base = sample[2] - table_z - margin
    fw, fd, fh = hand.finger_width, hand.finger_depth, hand.finger_half_height
    pw, ph, pl = hand.palm_half_width, hand.palm_half_height, hand.palm_length
    # a box corner at hand-frame (x_t + dx, c ± half_y, ± half_z) has world height above the
    # table base + r20 (x_t + dx) + r21 (c ± half_y) + r22 (± half_z) >= 0; the bounds of
    # every box end (front and back of the fingers and of the palm, at the grasp and the
    # pre-grasp pose) are computed at once, stacked along a first axis
    boxes = [
        (advance, -fd, width / 2 + fw, fh),  # fingers: from the (advanced) tips to the palm
        (-fd, -fd - pl, pw, ph),  # palm and wrist
    ]
    ends = [
        (dx, half_y, half_z)
        for pregrasp in (0.0, -PREGRASP_DISTANCE)
        for front, back, half_y, half_z in boxes
        for dx in (front + pregrasp, back + pregrasp)
    ]
    dx, half_y, half_z = (np.array(column)[:, None, None] for column in zip(*ends, strict=True))
    worst = -np.abs(r21) * half_y - np.abs(r22) * half_z
    const = base + r20 * dx + r21 * offsets[None, :] + worst  # (ends, R, P)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -const / r20
    flat = np.abs(r20) < 1e-9
    lo = np.where(~flat & (r20 > 0), np.maximum(-np.inf, bound.max(axis=0)), -np.inf)
    hi = np.where(~flat & (r20 < 0), np.minimum(np.inf, bound.min(axis=0)), np.inf)
    bad = flat & (const < 0).any(axis=0)
    return np.where(bad, np.inf, lo), np.where(bad, -np.inf, hi)


def _tips(
    q: np.ndarray,
    offsets: np.ndarray,
    width: float,
    hand: HandGeometry,
    cfg: PlannerConfig,
    lo: np.ndarray,
    hi: np.ndarray,
    advance: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Per rotation and placement (R, P): the deepest fingertip step (NaN when even the initial
    bite collides or breaks the table bounds) and whether the closing region there holds points.

    ``q`` (R, K, 3) are hand-frame points (set x = +inf to ignore one). The straight approach
    sweeps the fingers and the palm from behind, so a point in a finger's lane stops the
    fingertips at its depth (less ``advance``, how far the tips move forward while closing)
    and a point in the palm's lane stops the palm (the fingertips one finger length further).

    Only the pairs whose table bounds leave room for one step are evaluated: the fingertip can
    go no deeper than ``min(hi, finger_depth)``, so where even that depth breaks the bounds the
    pair is rejected whatever the points (on the env's clouds the table rules out about four
    pairs in five)."""
    fd = hand.finger_depth
    with np.errstate(invalid="ignore"):
        deepest = np.floor((np.minimum(hi, fd) - cfg.init_bite) / cfg.deepen_step + 1e-9)
    possible = (
        (lo <= hi) & (deepest >= 0) & (cfg.init_bite + deepest * cfg.deepen_step >= lo - 1e-9)
    )
    tip_out = np.full(lo.shape, np.nan)
    has_points = np.zeros(lo.shape, dtype=bool)
    r_idx, p_idx = np.nonzero(possible)
    if len(r_idx) == 0:
        return tip_out, has_points
    qs = q[r_idx]  # (pairs, K, 3)
    x = qs[:, :, 0]
    ay = np.abs(qs[:, :, 1] - offsets[p_idx][:, None])
    az = np.abs(qs[:, :, 2])
    x_f = np.where(az < hand.finger_half_height, x, np.inf)  # points at the fingers' height
    outside = ay >= width / 2
    finger = outside & (ay <= width / 2 + hand.finger_width)
    palm = (ay <= hand.palm_half_width) & (az < hand.palm_half_height)
    lim_f = np.where(finger, x_f, np.inf).min(axis=1, initial=np.inf) - advance
    lim_p = np.where(palm, x, np.inf).min(axis=1, initial=np.inf) + fd
    lo_s, hi_s = lo[r_idx, p_idx], hi[r_idx, p_idx]
    limit = np.minimum(np.minimum(lim_f, lim_p), np.minimum(hi_s, fd))
    with np.errstate(invalid="ignore"):
        steps = np.floor((limit - cfg.init_bite) / cfg.deepen_step + 1e-9)
    tip = cfg.init_bite + steps * cfg.deepen_step
    ok = (steps >= 0) & (tip >= lo_s - 1e-9) & (lo_s <= hi_s)
    tip = np.where(ok, tip, np.nan)
    t = tip[:, None]
    closing = ~outside & (x_f <= t) & (x_f >= t - fd)
    tip_out[r_idx, p_idx] = tip
    has_points[r_idx, p_idx] = closing.any(axis=1) & ok
    return tip_out, has_points


def rank_tier(depth: float, config: PlannerConfig | None = None) -> int:
    """0 for a candidate of ``depth`` deep enough to rank first (``config.min_depth``), else 1.

    Re-rankings of the planner's candidates (the confidence-guided completion agent) sort by
    this tier before their own score, as the planner does."""
    cfg = config or PlannerConfig()
    return 0 if depth >= cfg.min_depth - 1e-9 else 1


def plan_grasps(
    points: np.ndarray,
    *,
    viewpoint: np.ndarray | None = None,
    table_height: float | None = None,
    config: PlannerConfig | None = None,
    seed: int = 0,
) -> list[GraspCandidate]:
    """Ranked grasp candidates (best first) on ``points`` (N, 3), world frame.

    Args:
        points: any cloud (partial, completed, ground truth); non-finite rows are ignored.
        viewpoint: the camera position the cloud was seen from (normals are flipped toward
            it); ``None`` for complete clouds (see the module docstring).
        table_height: z of the supporting plane; candidates whose hand would pass below it
            (plus the margin) are rejected. ``None``: no table.
        config: parameters (:class:`PlannerConfig`).
        seed: seed of the sample selection.

    Returns:
        At most ``config.max_candidates`` candidates, best first (the deep enough ones by
        score, then the rest by score: see the module docstring); empty when the cloud has too
        few points or nothing fits.
    """
    cfg = config or PlannerConfig()
    hand = cfg.hand.geometry
    cloud = _prepare(points, cfg, None if viewpoint is None else np.asarray(viewpoint, float))
    if cloud is None:
        return []
    rng = np.random.default_rng(seed)
    n_vox = len(cloud.points)
    samples = rng.choice(n_vox, size=min(cfg.num_samples, n_vox), replace=False)
    frames, owners = _local_frames(cloud, samples, cfg.frame_radius)
    centroid = cloud.points.mean(axis=0)
    extent = float(np.linalg.norm(cloud.points.max(0) - cloud.points.min(0)))
    reach = hand.palm_length + PREGRASP_DISTANCE + hand.finger_depth
    cos_cone = np.cos(np.radians(cfg.friction_cone))
    W = hand.max_width
    offsets = np.linspace(-W / 2, W / 2, cfg.num_finger_placements + 2)[1:-1]
    both = viewpoint is None
    open_fully = (viewpoint is not None) if cfg.open_fully is None else bool(cfg.open_fully)
    table_z = -np.inf if table_height is None else float(table_height)
    found: list[tuple] = []
    turns = _turns(cfg.num_orientations)
    neighbourhoods = cloud.tree.query_ball_point(cloud.points[samples], min(reach, extent + 0.01))
    for owner, frame in zip(owners, frames, strict=True):
        s, nb = samples[owner], neighbourhoods[owner]
        p_s = cloud.points[s]
        nb = np.asarray(nb, dtype=np.int64)
        rel = cloud.points[nb] - p_s
        rots = _hand_rotations(frame, turns, both)
        q_all = np.matmul(rel[None], rots)  # (R, K, 3) hand-frame coordinates
        # points beyond the deepest fingertips or outside the palm's height never matter
        ignore = (q_all[:, :, 0] > hand.finger_depth + 1e-9) | (
            np.abs(q_all[:, :, 2]) >= hand.palm_half_height
        )
        q_all[:, :, 0] = np.where(ignore, np.inf, q_all[:, :, 0])
        # a point ignored in every orientation changes nothing below (an infinite x is never
        # in a finger's, the palm's or the closing region's way): leave it out of the search
        live = ~ignore.all(axis=0)
        if not live.all():
            q_all, ignore, nb = q_all[:, live], ignore[:, live], nb[live]
        if table_height is not None:
            lo, hi = _table_bounds(
                rots, p_s, offsets, W, hand, table_z, cfg.table_margin, 0.0
            )  # optimistic: the closing advance is checked once the width is known
        else:
            lo = np.full((len(rots), len(offsets)), -np.inf)
            hi = np.full((len(rots), len(offsets)), np.inf)
        tips, has_points = _tips(q_all, offsets, W, hand, cfg, lo, hi)
        for r_i in np.flatnonzero(has_points.any(axis=1)):
            feasible = np.flatnonzero(has_points[r_i])
            o_i = int(feasible[len(feasible) // 2])
            keep = ~ignore[r_i]
            cand = _finish_candidate(
                q_all[r_i][keep], nb[keep], rots[r_i], p_s, offsets[o_i], float(tips[r_i, o_i]),
                cloud, cfg, table_z, centroid, cos_cone, open_fully,
            )  # fmt: skip
            if cand is not None:
                found.append(cand)
    found.sort(key=lambda c: (rank_tier(c[7], cfg), -c[0]))
    out = []
    for item in found[: cfg.max_candidates]:
        out.append(_to_candidate(item, points, cloud, cfg))
    return out


def _closing_mask(
    q: np.ndarray, offset: float, width: float, tip: float, hand: HandGeometry
) -> np.ndarray:
    return (
        (np.abs(q[:, 1] - offset) < width / 2)
        & (np.abs(q[:, 2]) < hand.finger_half_height)
        & (q[:, 0] <= tip)
        & (q[:, 0] >= tip - hand.finger_depth)
    )


def _finish_candidate(
    q: np.ndarray,
    idx: np.ndarray,
    rot: np.ndarray,
    p_s: np.ndarray,
    offset: float,
    tip: float,
    cloud: _Cloud,
    cfg: PlannerConfig,
    table_z: float,
    centroid: np.ndarray,
    cos_cone: float,
    open_fully: bool,
) -> tuple | None:
    """Re-centre and narrow the hand, re-check it with the pads' closing advance, label and
    score; None if neither the narrowed nor the fully open hand passes."""
    hand = cfg.hand.geometry
    pad_depth = cfg.hand.kinematics.pad_depth_for_width
    W = hand.max_width
    inside = _closing_mask(q, offset, W, tip, hand)
    y_in = q[inside, 1]
    y0, y1 = float(y_in.min()), float(y_in.max())
    mid = (y0 + y1) / 2
    narrowed = (mid, min(W, (y1 - y0) + 2 * cfg.width_clearance))
    options = [(mid, W), (offset, W), narrowed] if open_fully else [narrowed, (offset, W)]
    chosen = None
    depth_at_points = pad_depth(max(y1 - y0, 0.0))
    for centre_y, width in options:
        # closing from `width` until the pads meet the points moves the tips forward by `adv`
        adv = depth_at_points - pad_depth(width)
        if np.isfinite(table_z):
            lo, hi = _table_bounds(
                rot[None], p_s, np.array([centre_y]), width, hand, table_z, cfg.table_margin, adv
            )
        else:
            lo, hi = np.full((1, 1), -np.inf), np.full((1, 1), np.inf)
        tips, ok = _tips(q[None], np.array([centre_y]), width, hand, cfg, lo, hi, adv)
        if ok[0, 0]:
            chosen = (centre_y, width, float(tips[0, 0]))
            break
    if chosen is None:
        return None
    centre_y, width, tip = chosen
    inside = _closing_mask(q, centre_y, width, tip, hand)
    y_in = q[inside, 1]
    y0, y1 = float(y_in.min()), float(y_in.max())
    normals = cloud.normals[idx[inside]] @ rot  # hand frame
    # the two sides' bands never share points: a sheet seen from one side is not antipodal
    band = min(cfg.contact_band, (y1 - y0) / 3)
    two_sided = (y1 - y0) >= 2 * cfg.voxel_size
    band_l = (y_in <= y0 + band) & two_sided
    band_r = (y_in >= y1 - band) & two_sided
    viable = np.abs(normals[:, 1]) >= cos_cone
    n_l = int(np.sum(band_l & viable))
    n_r = int(np.sum(band_r & viable))
    label = (
        2
        if (n_l >= cfg.min_viable and n_r >= cfg.min_viable)
        else (1 if max(n_l, n_r) >= cfg.min_viable else 0)
    )
    quality = 0.5 * (n_l / max(1, int(band_l.sum())) + n_r / max(1, int(band_r.sum())))
    centre_hand = np.array([tip - hand.centre_from_tip(), centre_y, 0.0])
    centre = p_s + rot @ centre_hand
    dist = float(np.linalg.norm(centre - centroid))
    centring = 1.0 - min(1.0, dist / 0.05)
    gravity = max(0.0, -float(rot[2, 0]))
    depth = (tip - cfg.init_bite) / max(1e-9, hand.finger_depth - cfg.init_bite)
    clearance = min(1.0, max(0.0, hand.max_width - (y1 - y0)) / 0.02)
    score = (
        2.0 * (label == 2)
        + cfg.w_antipodal * quality
        + cfg.w_centre * centring
        + cfg.w_gravity * gravity
        + cfg.w_depth * depth
        + cfg.w_clearance * clearance
    )
    return (score, centre, rot.copy(), width, label, quality, centring, depth, (n_l, n_r), p_s)


def _to_candidate(
    item: tuple, points: np.ndarray, cloud: _Cloud, cfg: PlannerConfig
) -> GraspCandidate:
    score, centre, rot, width, label, quality, centring, depth, viable, p_s = item
    hand = cfg.hand.geometry
    pts = np.asarray(points, dtype=np.float64)[cloud.finite_index]
    q = (pts - centre) @ rot
    half_pad = hand.centre_from_tip()
    inside = (
        (np.abs(q[:, 1]) < width / 2)
        & (np.abs(q[:, 2]) < hand.finger_half_height)
        & (q[:, 0] <= half_pad)
        & (q[:, 0] >= half_pad - hand.finger_depth)
    )
    return GraspCandidate(
        centre=centre,
        rotation=rot,
        width=float(width),
        score=float(score),
        antipodal=int(label),
        quality=float(quality),
        centring=float(centring),
        depth=float(depth),
        num_viable=viable,
        closing_indices=cloud.finite_index[inside],
        sample=p_s.copy(),
    )
