"""Object sets of the grasping env: procedural shapes, robosuite's meshes, a folder of user meshes.

Every model is a rigid object made of **convex parts** (MuJoCo collides each mesh geom as its
convex hull, so a union of convex parts collides exactly), expressed in its **object frame**:
origin at the centre of the complete object's axis-aligned bounding box, metres.

Sets (the env's ``objects=`` argument, :func:`object_set`):

``"procedural"`` (default)
    :data:`PROCEDURAL_FAMILIES` × :data:`PROCEDURAL_MODELS_PER_FAMILY` = 256 seeded models built
    with trimesh: boxes, cylinders, capsules, superquadrics, bottles (revolution profiles cut into
    convex frusta), mugs (solid body and a handle of convex tube segments), L/T-shaped blocks and
    dumbbells. A model's shape is a pure function of (family, index in the family); models are
    built on first use and cached in memory per process (:func:`functools.lru_cache`).
``"robosuite"``
    the meshes robosuite ships (bottle, bread, can, cereal, lemon, milk) at robosuite's scales.
    They are not convex; without ``coacd`` they collide as their convex hull (a warning says so).
a folder path
    every ``*.obj``, ``*.stl`` and ``*.ply`` below it (sorted by relative path; a file's family is
    its first sub-folder, ``"user"`` for files at the top). **Scale convention**: files are in
    metres; a mesh whose largest side exceeds 2 (it cannot be a graspable object in metres) is
    read as millimetres and multiplied by 0.001. Convex decomposition by ``coacd`` when it is
    installed (``pip install kdpe-gym[coacd]``), else the convex hull with a warning.

Every model is then scaled down uniformly, if needed, so that its narrowest width (the minimum
over directions of the convex hull's extent) is at most :data:`MAX_GRASP_WIDTH`: some grasp then
fits the 2F-85's 85 mm aperture with 7.5 mm clearance on each side. Procedural models are built
to be graspable on whichever face they rest: the two smaller sizes of boxes, cylinders, capsules,
superquadrics, bottles and dumbbells are at most 70 mm; mugs' bodies (without the handle) and
L/T blocks' arms are at most 70 mm wide.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAX_GRASP_WIDTH = 0.07
"""Largest narrowest-width of a model (metres): 85 mm aperture minus 2 × 7.5 mm clearance."""

PROCEDURAL_FAMILIES = (
    "box",
    "cylinder",
    "capsule",
    "superquadric",
    "bottle",
    "mug",
    "lt_block",
    "dumbbell",
)
"""The procedural families, in the set's order."""

PROCEDURAL_MODELS_PER_FAMILY = 32
"""Models per procedural family (8 × 32 = 256 models)."""

ROBOSUITE_OBJECTS = ("bottle", "bread", "can", "cereal", "lemon", "milk")
"""The robosuite meshes of the ``"robosuite"`` set."""

MESH_SUFFIXES = (".obj", ".stl", ".ply")
"""File types a user folder may hold."""

_PROCEDURAL_SEED = 14_2026


@dataclass(frozen=True)
class ModelInfo:
    """One model of an object set.

    Attributes:
        index: position in the set (``0 … len(set) - 1``), the env's model index.
        name: unique name in the set (``"box_003"``, ``"milk"``, a file's relative path).
        family: the family (procedural family, ``"robosuite"``, a user sub-folder).
        index_in_family: position among the models of its family (the split uses it).
    """

    index: int
    name: str
    family: str
    index_in_family: int


@dataclass(frozen=True)
class ObjectModel:
    """A rigid object as convex parts in its object frame (see the module docstring).

    Attributes:
        info: which model of which set.
        parts_vertices: per convex part, its vertices (V_i, 3), metres, object frame.
        parts_faces: per convex part, its triangles (F_i, 3) into its vertices (outward normals).
        density: kg/m³ (MuJoCo computes the mass from the parts' volumes).
        surface: the surface mesh ground truth is sampled on, as (vertices, faces); for unions
            of convex parts, ``None``: the union's surface is sampled from the parts (points
            inside another part are dropped).
        friction: sliding friction of the object's geoms.
    """

    info: ModelInfo
    parts_vertices: tuple[np.ndarray, ...]
    parts_faces: tuple[np.ndarray, ...]
    density: float
    surface: tuple[np.ndarray, np.ndarray] | None = None
    friction: float = 0.8
    _planes: list = field(default_factory=list, repr=False, compare=False)

    @property
    def extents(self) -> np.ndarray:
        """Side lengths (3,) of the complete object's bounding box (metres)."""
        allv = np.concatenate(self.parts_vertices)
        return allv.max(axis=0) - allv.min(axis=0)

    @property
    def vertices(self) -> np.ndarray:
        """All parts' vertices stacked (V, 3)."""
        return np.concatenate(self.parts_vertices)

    def mesh(self):
        """The object as one ``trimesh.Trimesh`` (the parts concatenated, or the surface mesh)."""
        import trimesh

        if self.surface is not None:
            return trimesh.Trimesh(self.surface[0], self.surface[1], process=False)
        return trimesh.util.concatenate(
            [
                trimesh.Trimesh(v, f, process=False)
                for v, f in zip(self.parts_vertices, self.parts_faces, strict=True)
            ]
        )

    def _part_planes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        if not self._planes:
            for v, f in zip(self.parts_vertices, self.parts_faces, strict=True):
                tri = v[f]
                n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
                norm = np.linalg.norm(n, axis=1)
                keep = norm > 1e-12
                n = n[keep] / norm[keep, None]
                self._planes.append((n, np.einsum("ij,ij->i", n, tri[keep, 0])))
        return self._planes

    def sample_surface(
        self, n: int, seed: int = 0, with_normals: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """``n`` points uniformly on the object's surface (object frame, float64).

        For a union of convex parts, points on one part that lie inside another are dropped
        (the union's surface). Deterministic in ``seed``. With ``with_normals`` also returns the
        outward unit normals (n, 3).
        """
        if n <= 0:
            raise ValueError(f"n must be positive, got {n}")
        rng = np.random.default_rng(seed)
        if self.surface is not None:
            pts, nrm = _sample_triangles(self.surface[0], self.surface[1], n, rng)
            return (pts, nrm) if with_normals else pts
        planes = self._part_planes()
        got_p: list[np.ndarray] = []
        got_n: list[np.ndarray] = []
        total = 0
        batch = int(n * 1.6) + 64
        for _ in range(20):
            p, nrm, owner = _sample_parts(self.parts_vertices, self.parts_faces, batch, rng)
            inside_other = np.zeros(len(p), dtype=bool)
            for j, (pn, pd) in enumerate(planes):
                if len(planes) == 1:
                    break
                others = owner != j
                inside = np.all(p[others] @ pn.T - pd < -1e-5, axis=1)
                idx = np.flatnonzero(others)[inside]
                inside_other[idx] = True
            got_p.append(p[~inside_other])
            got_n.append(nrm[~inside_other])
            total += int((~inside_other).sum())
            if total >= n:
                break
        pts = np.concatenate(got_p)[:n]
        nrm = np.concatenate(got_n)[:n]
        return (pts, nrm) if with_normals else pts


def _triangle_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    tri = v[f]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def _sample_triangles(
    v: np.ndarray, f: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    areas = _triangle_areas(v, f)
    choice = rng.choice(len(f), size=n, p=areas / areas.sum())
    tri = v[f[choice]]
    r1, r2 = rng.random((2, n, 1))
    flip = (r1 + r2) > 1
    r1 = np.where(flip, 1 - r1, r1)
    r2 = np.where(flip, 1 - r2, r2)
    pts = tri[:, 0] + r1 * (tri[:, 1] - tri[:, 0]) + r2 * (tri[:, 2] - tri[:, 0])
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    return pts, nrm


def _sample_parts(
    parts_v: tuple[np.ndarray, ...],
    parts_f: tuple[np.ndarray, ...],
    n: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v = np.concatenate(parts_v)
    offsets = np.cumsum([0] + [len(p) for p in parts_v[:-1]])
    f = np.concatenate([pf + o for pf, o in zip(parts_f, offsets, strict=True)])
    owner_f = np.concatenate([np.full(len(pf), i) for i, pf in enumerate(parts_f)])
    areas = _triangle_areas(v, f)
    choice = rng.choice(len(f), size=n, p=areas / areas.sum())
    tri = v[f[choice]]
    r1, r2 = rng.random((2, n, 1))
    flip = (r1 + r2) > 1
    r1 = np.where(flip, 1 - r1, r1)
    r2 = np.where(flip, 1 - r2, r2)
    pts = tri[:, 0] + r1 * (tri[:, 1] - tri[:, 0]) + r2 * (tri[:, 2] - tri[:, 0])
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    return pts, nrm, owner_f[choice]


# --------------------------------------------------------------------------- convex helpers


def convex_part(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``points`` as (vertices, outward triangles)."""
    import trimesh

    hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
    return np.asarray(hull.vertices, dtype=np.float64), np.asarray(hull.faces, dtype=np.int64)


def narrowest_width(vertices: np.ndarray) -> float:
    """Minimum over directions of the extent of ``vertices`` (the convex hull's minimum width).

    The minimum width of a convex polytope is attained along one of its face normals.
    """
    v, f = convex_part(vertices)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    proj = v @ n.T
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def _circle(radius: float, z: float, count: int = 24, center=(0.0, 0.0)) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.stack(
        [center[0] + radius * np.cos(a), center[1] + radius * np.sin(a), np.full(count, z)], 1
    )


def _frustum(r0: float, r1: float, z0: float, z1: float, count: int = 24) -> np.ndarray:
    return np.concatenate([_circle(r0, z0, count), _circle(r1, z1, count)])


def _box(half: np.ndarray, center=(0.0, 0.0, 0.0)) -> np.ndarray:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return signs * np.asarray(half) + np.asarray(center)


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# --------------------------------------------------------------------------- procedural


def _proc_box(rng: np.random.Generator) -> list[np.ndarray]:
    a = rng.uniform(0.03, 0.06)
    b = rng.uniform(max(a, 0.035), 0.07)
    c = rng.uniform(b, 0.16)
    return [_box(np.array([a, b, c])[rng.permutation(3)] / 2)]


def _proc_cylinder(rng: np.random.Generator) -> list[np.ndarray]:
    r = rng.uniform(0.018, 0.034)
    h = rng.uniform(0.04, 0.16)
    return [_frustum(r, r, -h / 2, h / 2, 32)]


def _proc_capsule(rng: np.random.Generator) -> list[np.ndarray]:
    r = rng.uniform(0.017, 0.033)
    length = rng.uniform(0.02, 0.10)
    u = np.linspace(0, np.pi / 2, 7)
    rings = []
    for sign in (-1, 1):
        for t in u:
            rings.append(_circle(r * np.cos(t), sign * (length / 2 + r * np.sin(t)), 24))
    return [np.concatenate(rings)]


def _proc_superquadric(rng: np.random.Generator) -> list[np.ndarray]:
    ax = np.array([rng.uniform(0.017, 0.035), rng.uniform(0.017, 0.035), rng.uniform(0.02, 0.07)])
    e1, e2 = rng.uniform(0.3, 1.6, 2)
    eta = np.linspace(-np.pi / 2, np.pi / 2, 11)
    omega = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    eta, omega = np.meshgrid(eta, omega)

    def f(w, m):
        return np.sign(np.cos(w)) * np.abs(np.cos(w)) ** m, np.sign(np.sin(w)) * np.abs(
            np.sin(w)
        ) ** m

    ce, se = f(eta, e1)
    co, so = f(omega, e2)
    pts = np.stack([ax[0] * ce * co, ax[1] * ce * so, ax[2] * se], -1).reshape(-1, 3)
    return [pts]


def _proc_bottle(rng: np.random.Generator) -> list[np.ndarray]:
    r = rng.uniform(0.022, 0.034)
    body = rng.uniform(0.07, 0.13)
    shoulder = rng.uniform(0.015, 0.035)
    neck_r = rng.uniform(0.009, 0.014)
    neck = rng.uniform(0.015, 0.035)
    base_r = r * rng.uniform(0.88, 1.0)
    z = 0.0
    parts = [_frustum(base_r, r, z, z + 0.01), _frustum(r, r, z + 0.01, z + body)]
    z += body
    parts.append(_frustum(r, neck_r, z, z + shoulder))
    z += shoulder
    parts.append(_frustum(neck_r, neck_r, z, z + neck))
    z += neck
    parts.append(_frustum(neck_r * 1.15, neck_r * 1.15, z - 0.004, z + 0.008))
    return parts


def _proc_mug(rng: np.random.Generator) -> list[np.ndarray]:
    r = rng.uniform(0.025, 0.034)
    h = rng.uniform(0.06, 0.11)
    tube = rng.uniform(0.005, 0.008)
    arc = rng.uniform(0.018, min(0.03, h / 2 - tube - 0.004))
    parts = [_frustum(r * rng.uniform(0.85, 1.0), r, 0.0, h, 32)]
    zc = h / 2
    cx = r - tube
    segments = 6
    angles = np.linspace(-np.pi / 2, np.pi / 2, segments + 1)
    for a0, a1 in itertools.pairwise(angles):
        pts = []
        for a in (a0, a1):
            center = np.array([cx + arc * np.cos(a), 0.0, zc + arc * np.sin(a)])
            radial = np.array([np.cos(a), 0.0, np.sin(a)])
            for t in np.linspace(0, 2 * np.pi, 12, endpoint=False):
                pts.append(center + tube * (np.cos(t) * radial + np.sin(t) * np.array([0, 1, 0])))
        parts.append(np.array(pts))
    return parts


def _proc_lt_block(rng: np.random.Generator) -> list[np.ndarray]:
    t = rng.uniform(0.025, 0.05)
    w1 = rng.uniform(0.025, 0.05)
    w2 = rng.uniform(0.025, 0.05)
    l1 = rng.uniform(0.08, 0.15)
    l2 = rng.uniform(0.05, 0.11)
    bar = _box(np.array([l1, w1, t]) / 2)
    if rng.random() < 0.5:  # L: the stem at one end of the bar
        stem = _box(np.array([w2, l2, t]) / 2, (l1 / 2 - w2 / 2, w1 / 2 + l2 / 2 - 0.002, 0))
    else:  # T: the stem at the middle
        stem = _box(np.array([w2, l2, t]) / 2, (0.0, w1 / 2 + l2 / 2 - 0.002, 0))
    return [bar, stem]


def _proc_dumbbell(rng: np.random.Generator) -> list[np.ndarray]:
    rb = rng.uniform(0.008, 0.016)
    length = rng.uniform(0.06, 0.12)
    re = rng.uniform(max(rb + 0.008, 0.02), 0.034)
    parts = [_frustum(rb, rb, -length / 2, length / 2, 24)]
    spheres = rng.random() < 0.5
    for sign in (-1, 1):
        if spheres:
            u = np.linspace(-np.pi / 2, np.pi / 2, 9)
            pts = np.concatenate(
                [_circle(re * np.cos(a), sign * length / 2 + re * np.sin(a), 20) for a in u]
            )
        else:
            th = rng.uniform(0.015, 0.03)
            z0 = sign * length / 2
            pts = _frustum(re, re, z0 - th / 2, z0 + th / 2, 24)
        parts.append(pts)
    return parts


_PROCEDURAL_BUILDERS: dict[str, Callable[[np.random.Generator], list[np.ndarray]]] = {
    "box": _proc_box,
    "cylinder": _proc_cylinder,
    "capsule": _proc_capsule,
    "superquadric": _proc_superquadric,
    "bottle": _proc_bottle,
    "mug": _proc_mug,
    "lt_block": _proc_lt_block,
    "dumbbell": _proc_dumbbell,
}


def _finish(
    info: ModelInfo,
    point_sets: list[np.ndarray],
    density: float,
    surface: tuple[np.ndarray, np.ndarray] | None = None,
) -> ObjectModel:
    """Hull every part, centre at the bounding-box centre, scale to fit the aperture."""
    hulls = [convex_part(p) for p in point_sets]
    allv = np.concatenate([h[0] for h in hulls])
    if surface is not None:
        allv = np.concatenate([allv, surface[0]])
    center = (allv.max(axis=0) + allv.min(axis=0)) / 2
    width = narrowest_width(allv)
    scale = min(1.0, MAX_GRASP_WIDTH / width) if width > 0 else 1.0
    parts_v = tuple(np.where(np.abs(c := (v - center) * scale) < 1e-12, 0.0, c) for v, _ in hulls)
    parts_f = tuple(f for _, f in hulls)
    surf = None if surface is None else ((surface[0] - center) * scale, surface[1])
    return ObjectModel(info, parts_v, parts_f, float(density), surf)


def box_model(
    size: tuple[float, float, float],
    density: float = 500.0,
    name: str = "box",
    family: str = "box",
    friction: float = 0.8,
) -> ObjectModel:
    """A box of side lengths ``size`` (metres), not rescaled (tests and custom sets)."""
    v, f = convex_part(_box(np.asarray(size, dtype=np.float64) / 2))
    return ObjectModel(ModelInfo(0, name, family, 0), (v,), (f,), float(density), None, friction)


def _procedural_model(info: ModelInfo) -> ObjectModel:
    family_id = PROCEDURAL_FAMILIES.index(info.family)
    rng = np.random.default_rng((_PROCEDURAL_SEED, family_id, info.index_in_family))
    parts = _PROCEDURAL_BUILDERS[info.family](rng)
    density = rng.uniform(250.0, 800.0)
    return _finish(info, parts, density)


# --------------------------------------------------------------------------- mesh files


def _load_mesh_file(path: Path, scale: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=True)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if scale is not None:
        v = v * scale
    elif float((v.max(axis=0) - v.min(axis=0)).max()) > 2.0:
        v = v * 0.001  # millimetres (see the module docstring)
    return v, np.asarray(mesh.faces, dtype=np.int64)


def _decompose(vertices: np.ndarray, faces: np.ndarray, name: str) -> list[np.ndarray]:
    """Convex parts of a mesh: coacd when installed, else its convex hull (with a warning)."""
    try:
        import coacd  # type: ignore[import-not-found]
    except ImportError:
        warnings.warn(
            f"coacd is not installed: mesh {name!r} collides as its convex hull "
            "(pip install kdpe-gym[coacd] for an approximate convex decomposition)",
            stacklevel=3,
        )
        return [vertices]
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), threshold=0.05, seed=0)
    return [np.asarray(p[0], dtype=np.float64) for p in parts]


def _robosuite_meshes_dir() -> Path:
    from kdpe_gym.grasping.gripper import robosuite_gripper_dir

    return robosuite_gripper_dir().parent / "objects"


def _robosuite_scale(name: str) -> float:
    import xml.etree.ElementTree as ET

    root = ET.parse(_robosuite_meshes_dir() / f"{name}.xml").getroot()
    for mesh in root.iter("mesh"):
        if mesh.get("scale"):
            return float(mesh.get("scale").split()[0])
    return 1.0


def _robosuite_model(info: ModelInfo) -> ObjectModel:
    folder = _robosuite_meshes_dir()
    v, f = _load_mesh_file(folder / "meshes" / f"{info.name}.stl", _robosuite_scale(info.name))
    parts = _decompose(v, f, info.name)
    return _finish(info, parts, 500.0, surface=(v, f))


# --------------------------------------------------------------------------- sets


@dataclass(frozen=True)
class ObjectSet:
    """An ordered list of models with their families; :meth:`load` builds one (cached).

    Attributes:
        name: ``"procedural"``, ``"robosuite"`` or the folder's resolved path.
        models: every model, in index order.
    """

    name: str
    models: tuple[ModelInfo, ...]
    root: Path | None = None
    builtin: tuple[ObjectModel, ...] | None = field(default=None, compare=False, hash=False)

    def __len__(self) -> int:
        return len(self.models)

    @property
    def families(self) -> tuple[str, ...]:
        """The families, in order of first appearance."""
        return tuple(dict.fromkeys(m.family for m in self.models))

    def family_of(self, index: int) -> str:
        """The family of model ``index``."""
        return self.model_info(index).family

    def model_info(self, index: int) -> ModelInfo:
        """The :class:`ModelInfo` of model ``index`` (``IndexError`` with the valid range)."""
        if not 0 <= int(index) < len(self.models):
            raise IndexError(f"model index {index} out of range 0..{len(self.models) - 1}")
        return self.models[int(index)]

    def load(self, index: int) -> ObjectModel:
        """Build (first call) or fetch (later calls) model ``index``."""
        info = self.model_info(index)
        if self.builtin is not None:
            return self.builtin[info.index]
        return _load_cached(self.name, info)

    @classmethod
    def from_models(cls, name: str, models: list[ObjectModel]) -> ObjectSet:
        """An in-memory set of ready models (tests, custom experiments); families are kept."""
        infos = _with_family_indices([(m.info.name, m.info.family) for m in models])
        rebuilt = tuple(
            ObjectModel(info, m.parts_vertices, m.parts_faces, m.density, m.surface, m.friction)
            for info, m in zip(infos, models, strict=True)
        )
        return cls(f"memory:{name}", infos, None, rebuilt)

    def fingerprint(self) -> str:
        """A short stable hash of the set's name and model names (splits use it for folders)."""
        text = self.name + "\n" + "\n".join(m.name for m in self.models)
        return hashlib.blake2b(text.encode(), digest_size=8).hexdigest()


@functools.lru_cache(maxsize=512)
def _load_cached(set_name: str, info: ModelInfo) -> ObjectModel:
    if set_name == "procedural":
        return _procedural_model(info)
    if set_name == "robosuite":
        return _robosuite_model(info)
    path = Path(set_name) / info.name
    v, f = _load_mesh_file(path)
    return _finish(info, _decompose(v, f, info.name), 500.0, surface=(v, f))


def _with_family_indices(entries: list[tuple[str, str]]) -> tuple[ModelInfo, ...]:
    counts: dict[str, int] = {}
    out = []
    for i, (name, family) in enumerate(entries):
        out.append(ModelInfo(i, name, family, counts.get(family, 0)))
        counts[family] = counts.get(family, 0) + 1
    return tuple(out)


@functools.cache
def _procedural_set() -> ObjectSet:
    entries = [
        (f"{family}_{j:03d}", family)
        for family in PROCEDURAL_FAMILIES
        for j in range(PROCEDURAL_MODELS_PER_FAMILY)
    ]
    return ObjectSet("procedural", _with_family_indices(entries))


@functools.cache
def _robosuite_set() -> ObjectSet:
    return ObjectSet(
        "robosuite", _with_family_indices([(n, "robosuite") for n in ROBOSUITE_OBJECTS])
    )


def _folder_set(folder: Path) -> ObjectSet:
    from kdpe_gym.errors import InputError, MissingInputError

    if not folder.is_dir():
        raise MissingInputError(
            f"object folder {folder} does not exist; pass 'procedural', 'robosuite' or a folder "
            "of OBJ/STL/PLY meshes"
        )
    files = sorted(
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_file() and p.suffix.lower() in MESH_SUFFIXES
    )
    if not files:
        raise InputError(f"object folder {folder} holds no {'/'.join(MESH_SUFFIXES)} files")
    entries = [(f, f.split("/")[0] if "/" in f else "user") for f in files]
    return ObjectSet(str(folder), _with_family_indices(entries), root=folder)


def object_set(objects: str | Path | ObjectSet = "procedural") -> ObjectSet:
    """The object set named by ``objects``: ``"procedural"``, ``"robosuite"``, or a folder."""
    if isinstance(objects, ObjectSet):
        return objects
    if objects == "procedural":
        return _procedural_set()
    if objects == "robosuite":
        return _robosuite_set()
    return _folder_set(Path(objects).expanduser().resolve())


def list_models(objects: str | Path | ObjectSet = "procedural") -> tuple[ModelInfo, ...]:
    """Every model of a set (index, name, family, index in family), without building any."""
    return object_set(objects).models


def load_model(objects: str | Path | ObjectSet, index: int) -> ObjectModel:
    """Model ``index`` of a set, built on first use and cached in memory."""
    return object_set(objects).load(index)
