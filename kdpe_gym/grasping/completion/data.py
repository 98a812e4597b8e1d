"""The completion dataset: (partial, complete) pairs in safetensors shards with a JSON manifest.

On-disk format (``FORMAT_VERSION`` 1), a folder::

    manifest.json              what was generated and which shards are finished
    shards/<split>-00000.safetensors

Each shard holds up to ``shard_size`` samples of one split as arrays (first axis = sample):

- ``partial`` float32 (S, 2048, 3): the observed cloud, **normalised frame**;
- ``complete`` float32 (S, 16384, 3): ground-truth surface points, normalised frame;
- ``camera_pose`` float32 (S, 4, 4): world-from-camera;
- ``frame_center`` float64 (S, 3), ``frame_scale`` float64 (S,): the normalised frame
  (``p_norm = (p_world - center) / scale``; the complete object's box centre and largest side);
- ``seed``, ``model``, ``view``, ``num_visible`` int64 (S,).

The shard's safetensors metadata has one key, ``kdpe_gym``: a JSON object with ``split`` and
``families`` (one per sample). One key, because safetensors writes its metadata map in no fixed
order, and the shard's bytes must be a function of its content.
The manifest (``manifest.json``) holds the format version, the source's description, the plan
(samples per split, base seed, shard size) and the finished shards with their sample counts and
SHA-256. Sample ``i`` of split ``s`` is the source's ``sample(s, base_seed + offset(s) + i)``,
so a shard is a pure function of (source, plan, shard index): a resumed generation writes the
same bytes as an uninterrupted one. Shards are written to a temporary file and renamed; the
manifest is rewritten atomically after each shard.

Reading is memory-mapped: :class:`CompletionDataset` opens shards with
``safetensors.safe_open`` and reads one sample's slices on demand.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from safetensors import safe_open
from safetensors.numpy import save_file

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.grasping.completion.frame import NormalisedFrame
from kdpe_gym.grasping.completion.sources import SPLITS, ShapeSample, ShapeSource, check_split

FORMAT_VERSION = 1
MANIFEST = "manifest.json"
SHARD_DIR = "shards"
METADATA_KEY = "kdpe_gym"
SPLIT_SEED_OFFSET = {"train": 0, "holdout_views": 10_000_000, "holdout_models": 20_000_000}
"""Seed offsets per split, so the three splits never share an env seed."""


@dataclass(frozen=True)
class DataPlan:
    """What a generation writes.

    Attributes:
        samples: samples per split, e.g. ``{"train": 800, "holdout_views": 100, ...}``.
        seed: base seed; sample ``i`` of split ``s`` uses ``seed + SPLIT_SEED_OFFSET[s] + i``.
        shard_size: samples per shard.
    """

    samples: Mapping[str, int]
    seed: int = 0
    shard_size: int = 64

    def __post_init__(self) -> None:
        for split, count in self.samples.items():
            check_split(split)
            if count < 0:
                raise InputError(f"samples for {split!r} must be ≥ 0, got {count}")
        if self.shard_size < 1:
            raise InputError(f"shard size must be ≥ 1, got {self.shard_size}")

    def to_json(self) -> dict[str, Any]:
        """JSON-safe form."""
        return {"samples": dict(self.samples), "seed": self.seed, "shard_size": self.shard_size}

    def shards(self) -> Iterator[tuple[str, int, list[int]]]:
        """(split, shard index, env seeds) of every shard, in writing order."""
        for split in SPLITS:
            count = int(self.samples.get(split, 0))
            base = self.seed + SPLIT_SEED_OFFSET[split]
            for index, start in enumerate(range(0, count, self.shard_size)):
                stop = min(count, start + self.shard_size)
                yield split, index, [base + i for i in range(start, stop)]


def shard_name(split: str, index: int) -> str:
    """File name of shard ``index`` of ``split``."""
    return f"{split}-{index:05d}.safetensors"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
    os.replace(tmp, path)


def shard_arrays(samples: list[ShapeSample], seeds: list[int]) -> dict[str, np.ndarray]:
    """The arrays of one shard from its samples (points converted to the normalised frame)."""
    return {
        "partial": np.stack([s.frame.to_normalised(s.partial) for s in samples]),
        "complete": np.stack([s.frame.to_normalised(s.complete) for s in samples]),
        "camera_pose": np.stack([s.camera_pose for s in samples]).astype(np.float32),
        "frame_center": np.array([s.frame.center for s in samples], dtype=np.float64),
        "frame_scale": np.array([s.frame.scale for s in samples], dtype=np.float64),
        "seed": np.asarray(seeds, dtype=np.int64),
        "model": np.array([s.model for s in samples], dtype=np.int64),
        "view": np.array([s.view for s in samples], dtype=np.int64),
        "num_visible": np.array([s.num_visible for s in samples], dtype=np.int64),
    }


def generate_dataset(
    source: ShapeSource,
    plan: DataPlan,
    out: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Write the dataset of ``plan`` from ``source`` into ``out``; returns ``out``.

    An existing folder is refused unless ``resume`` (continue: the plan and source must match
    the manifest's) or ``overwrite`` (delete and start over).
    """
    from tqdm import tqdm

    out = Path(out)
    manifest_path = out / MANIFEST
    header = {
        "format_version": FORMAT_VERSION,
        "source": source.describe(),
        "plan": plan.to_json(),
    }
    if out.exists() and any(out.iterdir()):
        if overwrite:
            shutil.rmtree(out)
        elif not resume:
            raise InputError(
                f"{out} exists; pass --resume to continue it or --overwrite to replace it"
            )
    if resume and manifest_path.is_file():
        manifest = json.loads(manifest_path.read_text())
        for key in ("format_version", "source", "plan"):
            if manifest.get(key) != json.loads(json.dumps(header[key])):
                raise InputError(
                    f"{out} was generated with a different {key} ({manifest.get(key)}); "
                    "resume with the same options or use --overwrite"
                )
    else:
        manifest = {**header, "shards": {}, "complete": False}
    (out / SHARD_DIR).mkdir(parents=True, exist_ok=True)
    _write_json_atomic(manifest_path, manifest)
    plan_shards = list(plan.shards())
    total = sum(len(seeds) for _, _, seeds in plan_shards)
    done = sum(
        manifest["shards"][shard_name(s, i)]["samples"]
        for s, i, _ in plan_shards
        if shard_name(s, i) in manifest["shards"]
    )
    with tqdm(
        total=total, initial=done, desc="completion-data", unit="shape", disable=not progress
    ) as bar:
        for split, index, seeds in plan_shards:
            name = shard_name(split, index)
            if name in manifest["shards"]:
                continue
            samples = []
            for seed in seeds:
                samples.append(source.sample(split, seed))
                bar.update(1)
            path = out / SHARD_DIR / name
            tmp = path.with_name(path.name + ".tmp")
            info = {"split": split, "families": [s.family for s in samples]}
            metadata = {METADATA_KEY: json.dumps(info, sort_keys=True)}
            save_file(shard_arrays(samples, seeds), str(tmp), metadata=metadata)
            os.replace(tmp, path)
            manifest["shards"][name] = {
                "split": split,
                "samples": len(seeds),
                "sha256": _sha256(path),
            }
            _write_json_atomic(manifest_path, manifest)
    manifest["complete"] = True
    _write_json_atomic(manifest_path, manifest)
    return out


@dataclass(frozen=True)
class SampleRef:
    """Where one sample lives: its shard file and row."""

    shard: Path
    row: int
    split: str
    family: str


class CompletionDataset:
    """A finished completion dataset, read lazily (memory-mapped) from its shards.

    ``splits`` restricts it to some splits (default all). ``dataset[i]`` is a dict of numpy
    arrays and values for sample ``i`` (keys of the shard format, plus ``split`` and
    ``family``); :meth:`stack` reads several at once.
    """

    def __init__(self, root: str | Path, splits: tuple[str, ...] | None = None) -> None:
        self.root = Path(root)
        manifest_path = self.root / MANIFEST
        if not manifest_path.is_file():
            raise MissingInputError(
                f"no completion dataset at {self.root} (no {MANIFEST}); write one with "
                "`kdpe-gym completion-data --out DIR`"
            )
        self.manifest = json.loads(manifest_path.read_text())
        if self.manifest.get("format_version") != FORMAT_VERSION:
            raise InputError(
                f"{self.root} has format {self.manifest.get('format_version')}, "
                f"expected {FORMAT_VERSION}"
            )
        if not self.manifest.get("complete"):
            raise InputError(
                f"{self.root} is unfinished; rerun `kdpe-gym completion-data` with --resume"
            )
        wanted = tuple(check_split(s) for s in (splits or SPLITS))
        self.refs: list[SampleRef] = []
        self._handles: dict[Path, Any] = {}
        for name in sorted(
            self.manifest["shards"], key=lambda n: (SPLITS.index(n.split("-")[0]), n)
        ):
            entry = self.manifest["shards"][name]
            if entry["split"] not in wanted:
                continue
            path = self.root / SHARD_DIR / name
            families = json.loads(self._open(path).metadata()[METADATA_KEY])["families"]
            self.refs += [
                SampleRef(path, row, entry["split"], family) for row, family in enumerate(families)
            ]

    def _open(self, path: Path):
        if path not in self._handles:
            if not path.is_file():
                raise MissingInputError(f"shard {path} listed in the manifest is missing")
            self._handles[path] = safe_open(str(path), framework="numpy")
        return self._handles[path]

    def __len__(self) -> int:
        return len(self.refs)

    def __getitem__(self, index: int) -> dict[str, Any]:
        ref = self.refs[index]
        handle = self._open(ref.shard)
        item: dict[str, Any] = {key: handle.get_slice(key)[ref.row] for key in handle.keys()}
        item["split"], item["family"] = ref.split, ref.family
        return item

    def frame(self, index: int) -> NormalisedFrame:
        """The normalised frame of sample ``index``."""
        item = self[index]
        center = item["frame_center"]
        return NormalisedFrame(
            (float(center[0]), float(center[1]), float(center[2])), float(item["frame_scale"])
        )

    def stack(
        self, indices: list[int] | np.ndarray, keys: tuple[str, ...] = ("partial", "complete")
    ) -> dict[str, np.ndarray]:
        """Arrays of ``keys`` for ``indices``, stacked along a new first axis."""
        items = [self[int(i)] for i in indices]
        return {key: np.stack([item[key] for item in items]) for key in keys}
