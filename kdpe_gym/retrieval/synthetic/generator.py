"""Generate the synthetic concept–context dataset in ConCon-Chi's layout (``retrieval-data``).

The generation is a plan followed by rendering. :func:`plan_dataset` decides everything from
the seed: the test concepts (with chimeras), which contexts apply to which concepts, the
concept pairs and triples of multi-concept contexts, the hard negatives (look-alike concepts
outside the concept table), the pre-training concepts (unlike the test ones) and contexts,
every file name and the view seed of every scene. :func:`generate_dataset` renders the scenes
of the plan with one OpenGL context, writes each image atomically (temporary file, then
``os.replace``) and the annotations last, so an interrupted run resumes by skipping finished
scenes and ends with the same bytes as an uninterrupted one.

Output::

    OUT/data/annotations/train.json   one row per test concept: its support images (support rooms)
    OUT/data/annotations/test.json    queries (+ negative rows), ConCon-Chi's keys
    OUT/data/images/*.png
    OUT/training_pairs/captions.jsonl image–caption pairs of other concepts (pre-training)
    OUT/training_pairs/images/*.png
    OUT/kdpe_gym_synthetic.json       the config, completion flag and Table 7.1 statistics
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image
from tqdm import tqdm

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval.datasets import dataset_statistics, load_conconchi
from kdpe_gym.retrieval.synthetic.captions import caption as draw_caption
from kdpe_gym.retrieval.synthetic.captions import flippable, scene_caption
from kdpe_gym.retrieval.synthetic.concepts import (
    ConceptDesign,
    design_concepts,
    design_training_concepts,
    lookalike,
)
from kdpe_gym.retrieval.synthetic.contexts import (
    HELD_OUT_CONTEXTS,
    SUPPORT_ROOMS,
    Context,
    evaluation_contexts,
    training_contexts,
)

MANIFEST = "kdpe_gym_synthetic.json"
TRAINING_DIR = "training_pairs"
CAPTIONS = "captions.jsonl"
FORMAT_VERSION = 2
PNG_COMPRESS_LEVEL = 3
SUPPORT_LABEL = "a photo of *"
IMAGES_PREFIX = "data/images/"


@dataclass(frozen=True)
class SyntheticConfig:
    """What to generate. The defaults are the package's default dataset.

    Attributes:
        seed: the one seed everything is drawn from.
        concepts: test concepts (the concept table).
        chimeras: how many of them are chimeric.
        images_per_query: images rendered per (concepts, context) query, each from its own
            viewpoint and lighting.
        support_images: support images per concept (train split), each in one of the
            support rooms (``contexts.SUPPORT_ROOMS``, used by no query).
        image_size: square image side in pixels.
        coverage: share of the concepts each single-concept context is applied to.
        pairs_per_context: concept pairs per two-concept context.
        triples_per_context: concept triples per three-concept context.
        negative_images: pool images of look-alike concepts that answer no query.
        contexts_per_kind: keep only the first N contexts of each kind (small test sets);
            ``None`` keeps all 62.
        training_concepts: concepts of the embedder-training set; none resembles a test
            concept or repeats a test chimera's pairing (``concepts.resembles``).
        training_chimeras: how many of them are chimeric.
        training_pairs: image–caption pairs of the training set (0: none).
        training_views: images rendered per training scene (the positives of one scene).
        training_image_size: side of the training images in pixels.
        scene_captions: share of the training images (outside the support rooms) captioned
            by their context alone (``captions.scene_caption``); 0, the default, names the
            concepts in every caption and draws the same captions as before the option.
    """

    seed: int = 0
    concepts: int = 20
    chimeras: int = 6
    images_per_query: int = 3
    support_images: int = 8
    image_size: int = 224
    coverage: float = 0.8
    pairs_per_context: int = 16
    triples_per_context: int = 8
    negative_images: int = 150
    contexts_per_kind: int | None = None
    training_concepts: int = 320
    training_chimeras: int = 50
    training_pairs: int = 24000
    training_views: int = 2
    training_image_size: int = 96
    scene_captions: float = 0.0

    def __post_init__(self) -> None:
        positive = ("concepts", "images_per_query", "support_images")
        for name in positive:
            if getattr(self, name) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.concepts < 3:
            raise InputError(f"concepts must be >= 3 (three-concept contexts), got {self.concepts}")
        if not 0 <= self.chimeras <= self.concepts:
            raise InputError(f"chimeras must lie in [0, concepts={self.concepts}]")
        if not 0 < self.coverage <= 1:
            raise InputError(f"coverage must lie in (0, 1], got {self.coverage}")
        for name in ("image_size", "training_image_size"):
            if getattr(self, name) < 32:
                raise InputError(f"{name} must be >= 32 pixels, got {getattr(self, name)}")
        if not 0.0 <= self.scene_captions < 1.0:
            raise InputError(f"scene_captions must lie in [0, 1), got {self.scene_captions}")
        if self.training_views < 1:
            raise InputError(f"training_views must be >= 1, got {self.training_views}")
        for name in (
            "pairs_per_context",
            "triples_per_context",
            "negative_images",
            "training_pairs",
        ):
            if getattr(self, name) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.contexts_per_kind is not None and self.contexts_per_kind < 1:
            raise InputError(
                f"contexts_per_kind must be >= 1 or None, got {self.contexts_per_kind}"
            )
        if self.training_pairs and not 0 <= self.training_chimeras <= self.training_concepts:
            raise InputError("training_chimeras must lie in [0, training_concepts]")
        if self.training_pairs and self.training_concepts < 3:
            raise InputError("training_concepts must be >= 3 when training pairs are generated")

    def as_dict(self) -> dict[str, Any]:
        """JSON-safe form (stored in the manifest, compared on ``--resume``)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class SceneJob:
    """One scene to render: its concepts, context, output files, view seed and image side
    (``None``: the dataset's ``image_size``)."""

    concepts: tuple[ConceptDesign, ...]
    context: Context | None
    files: tuple[str, ...]
    view_seed: int
    image_size: int | None = None


@dataclass(frozen=True)
class QueryRow:
    """A planned row of ``test.json``."""

    label: str
    concept_ids: tuple[int, ...]
    context: Context | None
    gts: tuple[str, ...]
    negative: bool = False


@dataclass(frozen=True)
class TrainingPairPlan:
    """A planned image–caption pair of the training set."""

    file: str
    caption: str
    concepts: tuple[str, ...]
    context: str
    kind: str
    scene: int
    flippable: bool


@dataclass(frozen=True)
class DatasetPlan:
    """Everything :func:`generate_dataset` writes, decided from the config alone."""

    config: SyntheticConfig
    concepts: tuple[ConceptDesign, ...]
    support: tuple[tuple[str, ...], ...]
    rows: tuple[QueryRow, ...]
    jobs: tuple[SceneJob, ...]
    training: tuple[TrainingPairPlan, ...]

    @property
    def image_count(self) -> int:
        """Images to render in total."""
        return sum(len(job.files) for job in self.jobs)


def _select(contexts: Sequence[Context], per_kind: int | None) -> tuple[Context, ...]:
    if per_kind is None:
        return tuple(contexts)
    kept: list[Context] = []
    counts: dict[str, int] = {}
    for context in contexts:
        if counts.get(context.kind, 0) < per_kind:
            kept.append(context)
            counts[context.kind] = counts.get(context.kind, 0) + 1
    return tuple(kept)


def _pool_names(files: Sequence[str]) -> tuple[str, ...]:
    """File names as the annotations give them: relative to ``data/images``."""
    return tuple(file.removeprefix(IMAGES_PREFIX) for file in files)


def _image_name(context: Context, names: Sequence[str], index: int) -> str:
    return f"data/images/{context.key}__{'+'.join(names)}__{index}.png"


def _draw_groups(
    rng: np.random.Generator, concepts: int, size: int, count: int
) -> list[tuple[int, ...]]:
    """``count`` distinct ordered groups of ``size`` distinct concept ids (fewer if impossible)."""
    groups: list[tuple[int, ...]] = []
    seen: set[tuple[int, ...]] = set()
    for _ in range(count * 20):
        if len(groups) == count:
            break
        group = tuple(int(i) for i in rng.choice(concepts, size, replace=False))
        if group not in seen:
            seen.add(group)
            groups.append(group)
    return groups


def plan_dataset(config: SyntheticConfig) -> DatasetPlan:
    """Decide every concept, query, file name and view seed of the dataset from ``config``."""
    streams = np.random.SeedSequence(config.seed).spawn(6)
    concept_rng, grid_rng, negative_rng, training_rng, view_rng, caption_rng = (
        np.random.default_rng(stream) for stream in streams
    )
    taken: set[str] = set()
    concepts = design_concepts(concept_rng, config.concepts, config.chimeras, taken)
    names = [c.name for c in concepts]
    jobs: list[SceneJob] = []

    def view_seed() -> int:
        return int(view_rng.integers(2**62))

    support = []
    for number, concept in enumerate(concepts):
        files = tuple(
            f"data/images/support__{concept.name}__{i}.png" for i in range(config.support_images)
        )
        support.append(files)
        for i, file in enumerate(files):
            room = SUPPORT_ROOMS[(number + i) % len(SUPPORT_ROOMS)]
            jobs.append(SceneJob((concept,), room, (file,), view_seed()))

    rows: list[QueryRow] = []
    contexts = _select(evaluation_contexts(), config.contexts_per_kind)
    applied = max(1, round(config.coverage * config.concepts))
    for context in contexts:
        if context.arity == 1:
            chosen = sorted(
                int(i) for i in grid_rng.choice(config.concepts, applied, replace=False)
            )
            groups = [(i,) for i in chosen]
        else:
            count = config.pairs_per_context if context.arity == 2 else config.triples_per_context
            groups = _draw_groups(grid_rng, config.concepts, context.arity, count)
        for group in groups:
            group_names = [names[i] for i in group]
            files = tuple(
                _image_name(context, group_names, i) for i in range(config.images_per_query)
            )
            jobs.append(SceneJob(tuple(concepts[i] for i in group), context, files, view_seed()))
            rows.append(QueryRow(context.label, group, context, _pool_names(files)))

    single = [c for c in contexts if c.arity == 1]
    for index in range(config.negative_images):
        source = concepts[int(negative_rng.integers(len(concepts)))]
        double = lookalike(negative_rng, source, taken)
        context = single[int(negative_rng.integers(len(single)))]
        files = (f"data/images/negative__{index:04d}.png",)
        jobs.append(SceneJob((double,), context, files, view_seed()))
        rows.append(QueryRow("", (), context, _pool_names(files), negative=True))

    training: list[TrainingPairPlan] = []
    if config.training_pairs:
        training_designs = design_training_concepts(
            training_rng, config.training_concepts, config.training_chimeras, concepts, taken
        )
        catalogue = (*training_contexts(), *SUPPORT_ROOMS)
        per_scene = config.training_views
        scenes = -(-config.training_pairs // per_scene)
        written = 0
        for scene_index in range(scenes):
            context = catalogue[int(training_rng.integers(len(catalogue)))]
            group = training_rng.choice(len(training_designs), context.arity, replace=False)
            members = tuple(training_designs[int(i)] for i in group)
            count = min(per_scene, config.training_pairs - written)
            files = tuple(
                f"{TRAINING_DIR}/images/train__{scene_index:05d}__{i}.png" for i in range(count)
            )
            written += count
            jobs.append(SceneJob(members, context, files, view_seed(), config.training_image_size))
            for file in files:
                text = draw_caption(context, members, caption_rng)
                if config.scene_captions and caption_rng.random() < config.scene_captions:
                    text = scene_caption(context) or text
                training.append(
                    TrainingPairPlan(
                        file=file,
                        caption=text,
                        concepts=tuple(m.name for m in members),
                        context=context.label,
                        kind=context.kind,
                        scene=scene_index,
                        flippable=flippable(context, text),
                    )
                )

    return DatasetPlan(
        config=config,
        concepts=concepts,
        support=tuple(_pool_names(files) for files in support),
        rows=tuple(rows),
        jobs=tuple(jobs),
        training=tuple(training),
    )


def _equivalent_keys(row: QueryRow) -> list[tuple[str, tuple[int, ...]]]:
    """Keys of the queries that describe the same scene as ``row`` (ADDITIONAL GTS)."""
    assert row.context is not None
    relation = row.context.relation
    ids = row.concept_ids
    if relation == "in_front_of":
        return [("behind", (ids[1], ids[0]))]
    if relation == "behind":
        return [("in_front_of", (ids[1], ids[0]))]
    if relation in ("next_to", "side_by_side"):
        keys = [("next_to", (ids[1], ids[0])), ("side_by_side", (ids[1], ids[0]))]
        other = "side_by_side" if relation == "next_to" else "next_to"
        return [*keys, (other, ids)]
    return []


def _annotations(plan: DatasetPlan) -> tuple[dict[str, Any], dict[str, Any]]:
    """(train.json, test.json) contents of the plan."""
    table = []
    for concept in plan.concepts:
        coarse, discriminative, rich = concept.descriptions()
        table.append(
            {
                "concepts": concept.name,
                "coarse": coarse,
                "discriminative": discriminative,
                "rich": rich,
                "chimeric": concept.chimeric,
                "categories": list(concept.categories),
            }
        )
    train_rows = [
        {
            "LABEL": SUPPORT_LABEL,
            "CONCEPTS": [concept_id],
            "GTS": list(files),
            "ADDITIONAL GTS": [],
            "KIND": "support",
            "ENV": "support",
        }
        for concept_id, files in enumerate(plan.support)
    ]
    by_key: dict[tuple[str, tuple[int, ...]], QueryRow] = {}
    for row in plan.rows:
        if not row.negative and row.context is not None and row.context.relation is not None:
            by_key[(row.context.relation, row.concept_ids)] = row
    test_rows = []
    for row in plan.rows:
        assert row.context is not None
        additional: list[str] = []
        if not row.negative and row.context.relation is not None:
            for key in _equivalent_keys(row):
                if key in by_key:
                    additional.extend(by_key[key].gts)
        test_rows.append(
            {
                "LABEL": row.label,
                "CONCEPTS": list(row.concept_ids),
                "GTS": list(row.gts),
                "ADDITIONAL GTS": additional,
                "KIND": "negative" if row.negative else row.context.kind,
                "ENV": row.context.key if row.context.room is not None else "studio",
            }
        )

    def split(rows: list[dict[str, Any]]) -> dict[str, Any]:
        return {
            "concepts": table,
            "max_gts": max(len(r["GTS"]) + len(r["ADDITIONAL GTS"]) for r in rows),
            "max_concepts": max(len(r["CONCEPTS"]) for r in rows),
            "data": rows,
        }

    return split(train_rows), split(test_rows)


def _write_atomic(path: Path, payload: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_bytes(payload)
    os.replace(temporary, path)


def _write_json(path: Path, content: Any) -> None:
    _write_atomic(path, (json.dumps(content, indent=1, ensure_ascii=False) + "\n").encode("utf-8"))


def _write_png(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp")
    Image.fromarray(image).save(temporary, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    os.replace(temporary, path)


def read_manifest(root: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The manifest of a generated dataset, or ``None`` if ``root`` has none."""
    path = Path(root) / MANIFEST
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def is_complete(root: str | os.PathLike[str]) -> bool:
    """Whether ``root`` holds a finished synthetic dataset."""
    manifest = read_manifest(root)
    return bool(manifest and manifest.get("complete"))


def _prepare_output(out: Path, config: SyntheticConfig, resume: bool, overwrite: bool) -> None:
    if resume and overwrite:
        raise InputError("--resume and --overwrite exclude each other")
    if out.exists() and not out.is_dir():
        raise InputError(f"{out} exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        if overwrite:
            if read_manifest(out) is None and not (out / "data").is_dir():
                raise InputError(
                    f"{out} does not look like a generated dataset (no {MANIFEST}); refusing "
                    "to delete it: choose another --out"
                )
            shutil.rmtree(out)
        elif resume:
            manifest = read_manifest(out)
            if manifest is None:
                raise InputError(f"{out} has no {MANIFEST}: nothing to resume; use --overwrite")
            # a manifest written before an option existed holds that option's default
            stored = {**SyntheticConfig().as_dict(), **(manifest.get("config") or {})}
            if stored != config.as_dict():
                raise InputError(
                    f"{out} was generated with another configuration ({manifest.get('config')});"
                    " resume with the same options, or use --overwrite"
                )
        else:
            raise InputError(
                f"{out} already exists: pass --resume to continue it or --overwrite to replace it"
            )
    out.mkdir(parents=True, exist_ok=True)
    _write_json(
        out / MANIFEST,
        {"format": FORMAT_VERSION, "config": config.as_dict(), "complete": False},
    )


def generate_dataset(
    out: str | os.PathLike[str],
    config: SyntheticConfig | None = None,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Render the synthetic dataset of ``config`` into ``out`` and return ``out``.

    Args:
        out: the dataset root to create (the folder that will hold ``data/``).
        config: what to generate (default: :class:`SyntheticConfig()`).
        resume: continue an interrupted generation with the same config (finished scenes are
            kept; the result is byte-identical to an uninterrupted run).
        overwrite: delete an existing generated dataset at ``out`` first.
        progress: show a tqdm progress bar over images.

    Raises:
        InputError: ``out`` exists without ``resume``/``overwrite``, or the config of the
            dataset to resume differs.
    """
    from kdpe_gym.retrieval.synthetic import rendition
    from kdpe_gym.retrieval.synthetic.renderer import SceneRenderer
    from kdpe_gym.retrieval.synthetic.scene import build_scene, sample_views

    config = config or SyntheticConfig()
    root = Path(out)
    _prepare_output(root, config, resume, overwrite)
    plan = plan_dataset(config)
    bar = tqdm(total=plan.image_count, desc="retrieval-data", unit="img", disable=not progress)
    try:
        largest = max(config.image_size, config.training_image_size)
        with SceneRenderer(largest) as renderer:
            for job in plan.jobs:
                targets = [root / file for file in job.files]
                if all(path.is_file() for path in targets):
                    bar.update(len(targets))
                    continue
                size = job.image_size or config.image_size
                scene = build_scene(job.concepts, job.context, size)
                views = sample_views(scene, len(targets), np.random.default_rng(job.view_seed))
                images = renderer.render(scene, views, size)
                for path, image in zip(targets, images, strict=True):
                    if job.context is not None and job.context.rendition is not None:
                        image = rendition.apply(job.context.rendition, image)
                    _write_png(path, image)
                    bar.update(1)
    finally:
        bar.close()
    train, test = _annotations(plan)
    annotations = root / "data" / "annotations"
    _write_json(annotations / "train.json", train)
    _write_json(annotations / "test.json", test)
    if plan.training:
        lines = [
            json.dumps(
                dataclasses.asdict(pair) | {"concepts": list(pair.concepts)}, ensure_ascii=False
            )
            for pair in plan.training
        ]
        _write_atomic(root / TRAINING_DIR / CAPTIONS, ("\n".join(lines) + "\n").encode("utf-8"))
    statistics = dataset_statistics(load_conconchi(root))
    _write_json(
        root / MANIFEST,
        {
            "format": FORMAT_VERSION,
            "config": config.as_dict(),
            "complete": True,
            "statistics": statistics.as_dict(),
            "training_pairs": len(plan.training),
            "held_out_contexts": sorted(
                c.label for c in evaluation_contexts() if c.key in HELD_OUT_CONTEXTS
            )
            if plan.training
            else [],
        },
    )
    return root
