"""Read a dataset in ConCon-Chi's on-disk layout into typed records, checking it whole first.

The layout is the one the official benchmark code (hsp-iit/concon-chi_benchmark) reads::

    ROOT/data/annotations/train.json   one concept per row: the concept's support images
    ROOT/data/annotations/test.json    the queries; every GTS image is in the pool
    ROOT/data/annotations/<split>.json any further split, read the same way
    ROOT/data/images/<file>

Each JSON holds ``concepts`` (a table with the concept name in column ``concepts`` and its
``coarse``, ``discriminative`` and ``rich`` descriptions, as a list of records or as columns;
``CONCEPTS`` entries index its rows), ``max_gts``, ``max_concepts`` and ``data``: rows with
``LABEL`` (the text, one ``*`` per concept, in the order of ``CONCEPTS``), ``CONCEPTS``,
``GTS`` and ``ADDITIONAL GTS`` (image file names), ``KIND`` (a context kind or a list of them;
``negative`` rows only add pool images) and ``ENV`` (where the images were taken).

Semantics, as in the official loader: the pool of a split is every image named in its rows'
``GTS`` (negative rows included), in row order, each file once; a query's ground truth is
``GTS + ADDITIONAL GTS`` restricted to the pool. :func:`load_conconchi` checks everything
(files present, ``*`` counts, concept ids, empty ground truths, one concept per support row,
the same concept table in both splits) before returning, and raises one
:class:`~kdpe_gym.errors.InputError` listing the problems with the file and row of each.

A concept table may carry an optional boolean column ``chimeric`` (the synthetic dataset of
this package writes it). Without it, a concept counts as chimeric when its name is one of the
six chimeras of the real ConCon-Chi (:data:`CONCONCHI_CHIMERAS`, case-insensitive).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from kdpe_gym.errors import InputError, MissingInputError

CONCONCHI_CHIMERAS: frozenset[str] = frozenset(
    {"BIRDYER", "RATMOUSDEV", "BOTTALIEN", "ALIENSER", "SNOX", "OCTOBAG"}
)
"""The chimeric concepts of the real ConCon-Chi (thesis ch. 7), by name."""

NEGATIVE_KIND = "negative"
DESCRIPTION_LEVELS: tuple[str, ...] = ("coarse", "discriminative", "rich")
_ROW_KEYS: tuple[str, ...] = ("LABEL", "CONCEPTS", "GTS", "ADDITIONAL GTS", "KIND", "ENV")
_MAX_LISTED_PROBLEMS = 12


@dataclass(frozen=True)
class Concept:
    """One personal concept (a row of the ``concepts`` table).

    Attributes:
        id: its row index, the value ``CONCEPTS`` entries hold.
        name: the concept's name (``BIRDYER``, ...).
        coarse: a category-level description ("a toy").
        discriminative: a short description that tells it from the others.
        rich: a long description of its parts, colours and textures.
        chimeric: whether it combines parts of two object categories.
    """

    id: int
    name: str
    coarse: str
    discriminative: str
    rich: str
    chimeric: bool

    def description(self, level: str) -> str:
        """The description at ``level`` (``"coarse"``, ``"discriminative"`` or ``"rich"``)."""
        if level not in DESCRIPTION_LEVELS:
            raise InputError(
                f"unknown description level {level!r}; use one of {', '.join(DESCRIPTION_LEVELS)}"
            )
        return str(getattr(self, level))


@dataclass(frozen=True)
class Query:
    """One evaluation query of a split (a non-negative row of its ``data``).

    Attributes:
        row: index of the row in the split file's ``data`` list.
        text: the query text (``LABEL``), one ``*`` per concept.
        concept_ids: the concepts of the ``*``s, in order.
        kinds: the context kind(s) of the row (``KIND``, always as a tuple).
        env: where the images were taken (``ENV``).
        gts: the row's own images (``GTS``).
        additional_gts: further images that also answer it (``ADDITIONAL GTS``), possibly
            outside the pool.
        ground_truth: sorted pool indices of ``gts + additional_gts`` that are in the pool.
    """

    row: int
    text: str
    concept_ids: tuple[int, ...]
    kinds: tuple[str, ...]
    env: str
    gts: tuple[str, ...]
    additional_gts: tuple[str, ...]
    ground_truth: tuple[int, ...]

    @property
    def is_multi_concept(self) -> bool:
        """Whether the query composes more than one concept."""
        return len(self.concept_ids) > 1

    @property
    def context(self) -> str:
        """The query's context: its text, which names the context around the ``*``s."""
        return self.text


@dataclass(frozen=True)
class SupportRow:
    """One row of the support (training) split: images of a single concept."""

    row: int
    concept_id: int
    text: str
    images: tuple[str, ...]


@dataclass(frozen=True)
class ConConChiDataset:
    """A loaded, validated split with its concepts, support images and pool.

    Attributes:
        root: the dataset root (the folder holding ``data/``).
        split: the evaluated split's name (``"test"``).
        support_split: the split the support images come from (``"train"``).
        concepts: the concept table; ``concepts[i].id == i``.
        support: per concept id, its support image file names (all rows of the support split
            for that concept, in file order, each file once).
        queries: the evaluation queries, in file order (negative rows excluded).
        pool_files: the pool's image file names; scores are given in this order.
        max_concepts: the split's ``max_concepts``.
        max_gts: the split's ``max_gts``.
    """

    root: Path
    split: str
    support_split: str
    concepts: tuple[Concept, ...]
    support: tuple[tuple[str, ...], ...]
    queries: tuple[Query, ...]
    pool_files: tuple[str, ...]
    max_concepts: int
    max_gts: int

    @property
    def images_dir(self) -> Path:
        """The folder the image file names are relative to."""
        return self.root / "data" / "images"

    def image_path(self, file_name: str) -> Path:
        """The path of one image file of the dataset."""
        return self.images_dir / file_name

    def support_paths(self, concept_id: int) -> tuple[Path, ...]:
        """Paths of every support image of one concept."""
        return tuple(self.image_path(name) for name in self.support[concept_id])

    @property
    def pool_paths(self) -> tuple[Path, ...]:
        """Paths of the pool images, in score order."""
        return tuple(self.image_path(name) for name in self.pool_files)

    @property
    def kinds(self) -> tuple[str, ...]:
        """Every context kind of the queries, sorted."""
        return tuple(sorted({kind for query in self.queries for kind in query.kinds}))


def annotations_dir(root: str | os.PathLike[str]) -> Path:
    """``ROOT/data/annotations``, where the split files live."""
    return Path(root) / "data" / "annotations"


def available_splits(root: str | os.PathLike[str]) -> tuple[str, ...]:
    """The split names present under ``ROOT/data/annotations`` (``("test", "train")``...)."""
    folder = annotations_dir(root)
    if not folder.is_dir():
        return ()
    return tuple(sorted(path.stem for path in folder.glob("*.json")))


class _Problems:
    """Collects validation problems so that one error lists all of them."""

    def __init__(self) -> None:
        self.items: list[str] = []

    def add(self, message: str) -> None:
        self.items.append(message)

    def raise_if_any(self, root: Path) -> None:
        if not self.items:
            return
        shown = self.items[:_MAX_LISTED_PROBLEMS]
        more = len(self.items) - len(shown)
        tail = f"; and {more} more" if more > 0 else ""
        raise InputError(
            f"{root} is not a valid ConCon-Chi-layout dataset ({len(self.items)} problems): "
            + "; ".join(shown)
            + tail
            + ". Fix the annotations or regenerate the dataset (kdpe-gym retrieval-data)."
        )


def _read_json(path: Path) -> dict[str, Any]:
    try:
        with path.open("r", encoding="utf-8") as handle:
            content = json.load(handle)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc}); the split file is corrupt") from exc
    if not isinstance(content, dict):
        raise InputError(f"{path}: expected a JSON object with 'concepts' and 'data'")
    return content


def _concept_columns(table: Any, where: str, problems: _Problems) -> list[dict[str, Any]]:
    """The concept table as a list of records, from either records or columns."""
    if isinstance(table, list):
        if not all(isinstance(item, Mapping) for item in table):
            problems.add(f"{where}: 'concepts' is a list whose entries are not all objects")
            return []
        return [dict(item) for item in table]
    if isinstance(table, Mapping):
        columns: dict[str, list[Any]] = {}
        for key, column in table.items():
            if isinstance(column, Mapping):
                # pandas' default orient: {"column": {"0": value, "1": value}}
                ordered = sorted(column.items(), key=lambda item: int(item[0]))
                columns[key] = [value for _, value in ordered]
            elif isinstance(column, list):
                columns[key] = list(column)
            else:
                problems.add(f"{where}: column {key!r} of 'concepts' is not a list")
                return []
        lengths = {len(values) for values in columns.values()}
        if len(lengths) > 1:
            problems.add(f"{where}: the columns of 'concepts' have different lengths {lengths}")
            return []
        count = lengths.pop() if lengths else 0
        return [{key: values[i] for key, values in columns.items()} for i in range(count)]
    problems.add(f"{where}: 'concepts' must be a list of records or a table of columns")
    return []


def _parse_concepts(table: Any, where: str, problems: _Problems) -> tuple[Concept, ...]:
    concepts: list[Concept] = []
    for index, record in enumerate(_concept_columns(table, where, problems)):
        missing = [key for key in ("concepts", *DESCRIPTION_LEVELS) if key not in record]
        if missing:
            problems.add(f"{where}: concept {index} lacks {', '.join(missing)}")
            continue
        name = str(record["concepts"])
        chimeric = record.get("chimeric")
        concepts.append(
            Concept(
                id=index,
                name=name,
                coarse=str(record["coarse"]),
                discriminative=str(record["discriminative"]),
                rich=str(record["rich"]),
                chimeric=bool(chimeric)
                if chimeric is not None
                else name.upper() in CONCONCHI_CHIMERAS,
            )
        )
    if not concepts:
        problems.add(f"{where}: the concept table is empty")
    return tuple(concepts)


def _as_names(value: Any) -> tuple[str, ...] | None:
    if isinstance(value, str):
        return (value,)
    if isinstance(value, list) and all(isinstance(item, str) for item in value):
        return tuple(value)
    return None


def _as_ids(value: Any) -> tuple[int, ...] | None:
    if isinstance(value, int) and not isinstance(value, bool):
        return (value,)
    if isinstance(value, list) and all(
        isinstance(item, int) and not isinstance(item, bool) for item in value
    ):
        return tuple(value)
    return None


@dataclass(frozen=True)
class _Row:
    index: int
    label: str
    concept_ids: tuple[int, ...]
    gts: tuple[str, ...]
    additional_gts: tuple[str, ...]
    kinds: tuple[str, ...]
    env: str

    @property
    def is_negative(self) -> bool:
        return NEGATIVE_KIND in self.kinds


@dataclass(frozen=True)
class _Split:
    path: Path
    concepts: tuple[Concept, ...]
    rows: tuple[_Row, ...]
    max_concepts: int
    max_gts: int


def _parse_split(path: Path, images: frozenset[str], problems: _Problems) -> _Split:
    """Parse one split file, adding every problem found (rows are named by their index)."""
    content = _read_json(path)
    where = path.name
    for key in ("concepts", "data", "max_gts", "max_concepts"):
        if key not in content:
            problems.add(f"{where}: missing key {key!r}")
    concepts = _parse_concepts(content.get("concepts", []), where, problems)
    max_gts = content.get("max_gts", 0)
    max_concepts = content.get("max_concepts", 0)
    if not isinstance(max_gts, int) or not isinstance(max_concepts, int):
        problems.add(f"{where}: 'max_gts' and 'max_concepts' must be integers")
        max_gts, max_concepts = 0, 0
    data = content.get("data", [])
    if isinstance(data, Mapping):
        data = _concept_columns(data, where, problems)
    if not isinstance(data, list):
        problems.add(f"{where}: 'data' must be a list of rows")
        data = []
    rows: list[_Row] = []
    for index, raw in enumerate(data):
        here = f"{where} row {index}"
        if not isinstance(raw, Mapping):
            problems.add(f"{here}: not an object")
            continue
        missing = [key for key in _ROW_KEYS if key not in raw]
        if missing:
            problems.add(f"{here}: missing {', '.join(repr(key) for key in missing)}")
            continue
        label, env = raw["LABEL"], raw["ENV"]
        concept_ids = _as_ids(raw["CONCEPTS"])
        gts, additional = _as_names(raw["GTS"]), _as_names(raw["ADDITIONAL GTS"])
        kinds = _as_names(raw["KIND"])
        if not isinstance(label, str) or concept_ids is None or kinds is None:
            problems.add(f"{here}: LABEL must be text, CONCEPTS integer ids, KIND text")
            continue
        if gts is None or additional is None:
            problems.add(f"{here}: GTS and ADDITIONAL GTS must be lists of file names")
            continue
        row = _Row(index, label, concept_ids, gts, additional, kinds, str(env))
        if not row.is_negative:
            if label.count("*") != len(concept_ids):
                problems.add(
                    f"{here}: LABEL {label!r} has {label.count('*')} '*' but CONCEPTS lists "
                    f"{len(concept_ids)} concept(s)"
                )
            if len(concept_ids) > max_concepts:
                problems.add(
                    f"{here}: {len(concept_ids)} concepts exceed max_concepts={max_concepts}"
                )
        unknown = [cid for cid in concept_ids if not 0 <= cid < len(concepts)]
        if unknown:
            problems.add(
                f"{here}: unknown concept id(s) {unknown} (the table has {len(concepts)} concepts)"
            )
        absent = [name for name in gts if name not in images]
        if absent:
            problems.add(
                f"{here}: {len(absent)} GTS image(s) missing from data/images, e.g. {absent[0]!r}"
            )
        rows.append(row)
    return _Split(path, concepts, tuple(rows), max_concepts, max_gts)


def _unique_in_order(names: Iterable[str]) -> tuple[str, ...]:
    return tuple(dict.fromkeys(names))


def _image_names(images_dir: Path) -> frozenset[str]:
    """Every file below ``images_dir``, as paths relative to it with ``/`` separators."""
    names: set[str] = set()
    for folder, _, files in os.walk(images_dir):
        relative = Path(folder).relative_to(images_dir)
        for name in files:
            names.add((relative / name).as_posix() if relative.parts else name)
    return frozenset(names)


def load_conconchi(
    root: str | os.PathLike[str], split: str = "test", support_split: str = "train"
) -> ConConChiDataset:
    """Load and validate a ConCon-Chi-layout dataset: the concepts, support images and queries.

    Args:
        root: the folder that holds ``data/annotations`` and ``data/images``.
        split: the evaluated split (``test``, or any ``<split>.json`` beside it).
        support_split: the split whose one-concept rows give each concept's support images.

    Returns:
        The validated :class:`ConConChiDataset`.

    Raises:
        MissingInputError: the root, a split file or the images folder does not exist.
        InputError: anything in the annotations is wrong; the message lists every problem
            with its file and row.
    """
    root_path = Path(root)
    folder = annotations_dir(root_path)
    images_dir = root_path / "data" / "images"
    if not folder.is_dir() or not images_dir.is_dir():
        raise MissingInputError(
            f"{root_path} has no data/annotations and data/images folders: point root at a "
            "ConCon-Chi copy, or generate a synthetic one with `kdpe-gym retrieval-data --out DIR`"
        )
    for name in {split, support_split}:
        if not (folder / f"{name}.json").is_file():
            present = ", ".join(available_splits(root_path)) or "none"
            raise MissingInputError(
                f"{folder / (name + '.json')} does not exist (splits present: {present})"
            )
    images = _image_names(images_dir)
    problems = _Problems()
    evaluated = _parse_split(folder / f"{split}.json", images, problems)
    support_rows = _parse_split(folder / f"{support_split}.json", images, problems)

    if [c.name for c in evaluated.concepts] != [c.name for c in support_rows.concepts]:
        problems.add(
            f"{split}.json and {support_split}.json have different concept tables (names or "
            "order differ): CONCEPTS ids would mean different concepts"
        )
    concepts = evaluated.concepts
    support: list[list[str]] = [[] for _ in concepts]
    for row in support_rows.rows:
        here = f"{support_split}.json row {row.index}"
        if row.is_negative:
            continue
        if len(row.concept_ids) != 1:
            problems.add(f"{here}: a support row must hold exactly one concept")
            continue
        if not row.gts:
            problems.add(f"{here}: a support row without images")
        if 0 <= row.concept_ids[0] < len(support):
            support[row.concept_ids[0]].extend(row.gts)
    for concept, files in zip(concepts, support, strict=True):
        if not files:
            problems.add(
                f"{support_split}.json: concept {concept.id} ({concept.name}) has no images"
            )

    pool_files = _unique_in_order(name for row in evaluated.rows for name in row.gts)
    pool_index = {name: i for i, name in enumerate(pool_files)}
    queries: list[Query] = []
    for row in evaluated.rows:
        if row.is_negative:
            continue
        ground_truth = tuple(
            sorted(
                {pool_index[name] for name in (*row.gts, *row.additional_gts) if name in pool_index}
            )
        )
        if not ground_truth:
            problems.add(f"{split}.json row {row.index}: no ground-truth image in the pool")
            continue
        if len(ground_truth) > evaluated.max_gts:
            problems.add(
                f"{split}.json row {row.index}: {len(ground_truth)} ground-truth images exceed "
                f"max_gts={evaluated.max_gts}"
            )
        queries.append(
            Query(
                row=row.index,
                text=row.label,
                concept_ids=row.concept_ids,
                kinds=row.kinds,
                env=row.env,
                gts=row.gts,
                additional_gts=row.additional_gts,
                ground_truth=ground_truth,
            )
        )
    if not queries:
        problems.add(f"{split}.json: no queries (every row is negative)")
    problems.raise_if_any(root_path)
    return ConConChiDataset(
        root=root_path,
        split=split,
        support_split=support_split,
        concepts=concepts,
        support=tuple(_unique_in_order(files) for files in support),
        queries=tuple(queries),
        pool_files=pool_files,
        max_concepts=evaluated.max_concepts,
        max_gts=evaluated.max_gts,
    )


def load_support_rows(root: str | os.PathLike[str], split: str = "train") -> tuple[SupportRow, ...]:
    """The rows of a support split as records (text and images of one concept each).

    Validated like :func:`load_conconchi` validates the split it evaluates.
    """
    root_path = Path(root)
    path = annotations_dir(root_path) / f"{split}.json"
    if not path.is_file():
        raise MissingInputError(f"{path} does not exist")
    problems = _Problems()
    parsed = _parse_split(path, _image_names(root_path / "data" / "images"), problems)
    rows = []
    for row in parsed.rows:
        if row.is_negative:
            continue
        if len(row.concept_ids) != 1:
            problems.add(
                f"{path.name} row {row.index}: a support row must hold exactly one concept"
            )
            continue
        rows.append(SupportRow(row.index, row.concept_ids[0], row.label, row.gts))
    problems.raise_if_any(root_path)
    return tuple(rows)


def load_image(path: str | os.PathLike[str], size: int | None = None) -> np.ndarray:
    """Read an image as an H×W×3 uint8 RGB array.

    With ``size``, the shorter side is resized to ``size`` (bicubic) and the centre is cropped
    to ``size``×``size`` (CLIP's preprocessing geometry), so images of any shape stack.
    """
    with Image.open(path) as image:
        rgb = image.convert("RGB")
        if size is not None:
            if size < 1:
                raise ValueError(f"size must be >= 1, got {size}")
            width, height = rgb.size
            scale = size / min(width, height)
            resized = (max(size, round(width * scale)), max(size, round(height * scale)))
            rgb = rgb.resize(resized, Image.Resampling.BICUBIC)
            left = (resized[0] - size) // 2
            top = (resized[1] - size) // 2
            rgb = rgb.crop((left, top, left + size, top + size))
        return np.asarray(rgb, dtype=np.uint8).copy()


class ImagePool(Sequence[np.ndarray]):
    """The image pool of a split, loaded lazily: ``pool[i]`` reads image ``i`` from disk.

    Index ``i`` is the position of the image's score in the env's action. ``files`` and
    ``paths`` name the images; ``identity`` is a string that is equal for two pools of the
    same dataset root and split (a key for caching embeddings).
    """

    def __init__(self, dataset: ConConChiDataset) -> None:
        self.files: tuple[str, ...] = dataset.pool_files
        self.paths: tuple[Path, ...] = dataset.pool_paths
        self.identity: str = f"{dataset.root.resolve()}::{dataset.split}"

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, index: int) -> np.ndarray:  # type: ignore[override]
        if isinstance(index, slice):
            raise TypeError("ImagePool is indexed one image at a time: pool[i]")
        return load_image(self.paths[index])

    def load(self, index: int, size: int | None = None) -> np.ndarray:
        """Image ``index``, optionally resized and centre-cropped to ``size``×``size``."""
        return load_image(self.paths[index], size)

    def __repr__(self) -> str:
        return f"ImagePool({len(self)} images of {self.identity})"


@dataclass(frozen=True)
class DatasetStatistics:
    """The statistics of thesis Table 7.1 for one split.

    Attributes:
        concepts: concepts in the table.
        chimeric_concepts: how many of them are chimeric.
        contexts: distinct contexts (query texts) of the split.
        contexts_per_concept: mean number of distinct contexts a concept appears in.
        concepts_per_context: mean number of distinct concepts a context is paired with.
        queries: evaluation queries.
        multi_concept_queries: queries with two or more ``*``.
        pool_size: images in the pool.
        images_per_query: mean ground-truth images per query.
        support_images_per_concept: mean support images per concept.
        kinds: number of queries per context kind.
    """

    concepts: int
    chimeric_concepts: int
    contexts: int
    contexts_per_concept: float
    concepts_per_context: float
    queries: int
    multi_concept_queries: int
    pool_size: int
    images_per_query: float
    support_images_per_concept: float
    kinds: Mapping[str, int]

    def as_dict(self) -> dict[str, Any]:
        """JSON-safe form (for ``stats.json`` and reports)."""
        return {
            "concepts": self.concepts,
            "chimeric_concepts": self.chimeric_concepts,
            "contexts": self.contexts,
            "contexts_per_concept": self.contexts_per_concept,
            "concepts_per_context": self.concepts_per_context,
            "queries": self.queries,
            "multi_concept_queries": self.multi_concept_queries,
            "pool_size": self.pool_size,
            "images_per_query": self.images_per_query,
            "support_images_per_concept": self.support_images_per_concept,
            "kinds": dict(self.kinds),
        }

    def markdown(self) -> str:
        """Table 7.1's columns as a markdown table."""
        header = (
            "| concepts (chimeric) | contexts | CONTEXTS/CONCEPT | CONCEPTS/CONTEXT | queries "
            "(multi-concept) | pool size | images per query | support images per concept |"
        )
        return "\n".join(
            [
                header,
                "|---:|---:|---:|---:|---:|---:|---:|---:|",
                f"| {self.concepts} ({self.chimeric_concepts}) | {self.contexts} | "
                f"{self.contexts_per_concept:.1f} | {self.concepts_per_context:.2f} | "
                f"{self.queries} ({self.multi_concept_queries}) | {self.pool_size} | "
                f"{self.images_per_query:.2f} | {self.support_images_per_concept:.1f} |",
            ]
        )


def dataset_statistics(dataset: ConConChiDataset) -> DatasetStatistics:
    """Table 7.1's statistics of a loaded split; a context is a distinct query text."""
    contexts_of: dict[int, set[str]] = {c.id: set() for c in dataset.concepts}
    concepts_of: dict[str, set[int]] = {}
    kinds: dict[str, int] = {}
    for query in dataset.queries:
        concepts_of.setdefault(query.context, set()).update(query.concept_ids)
        for concept_id in query.concept_ids:
            contexts_of[concept_id].add(query.context)
        for kind in query.kinds:
            kinds[kind] = kinds.get(kind, 0) + 1
    queries = dataset.queries
    return DatasetStatistics(
        concepts=len(dataset.concepts),
        chimeric_concepts=sum(c.chimeric for c in dataset.concepts),
        contexts=len(concepts_of),
        contexts_per_concept=_mean(len(v) for v in contexts_of.values()),
        concepts_per_context=_mean(len(v) for v in concepts_of.values()),
        queries=len(queries),
        multi_concept_queries=sum(q.is_multi_concept for q in queries),
        pool_size=len(dataset.pool_files),
        images_per_query=_mean(len(q.ground_truth) for q in queries),
        support_images_per_concept=_mean(len(files) for files in dataset.support),
        kinds=dict(sorted(kinds.items())),
    )


def _mean(values: Iterable[int]) -> float:
    items: Sequence[int] = list(values)
    return float(sum(items) / len(items)) if items else 0.0
