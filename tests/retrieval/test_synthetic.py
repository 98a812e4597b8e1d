"""The synthetic concept–context dataset: its design, rendering, reproducibility and resume."""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from kdpe_gym.errors import InputError
from kdpe_gym.retrieval import commands
from kdpe_gym.retrieval.datasets import dataset_statistics, load_conconchi
from kdpe_gym.retrieval.synthetic import (
    SyntheticConfig,
    default_dataset_root,
    generate_dataset,
    is_complete,
    load_training_pairs,
    plan_dataset,
)
from kdpe_gym.retrieval.synthetic.captions import caption, flippable, scene_caption
from kdpe_gym.retrieval.synthetic.concepts import ROLES, design_concepts, resembles
from kdpe_gym.retrieval.synthetic.contexts import (
    HELD_OUT_CONTEXTS,
    KINDS,
    SUPPORT_ROOMS,
    evaluation_contexts,
    training_contexts,
    training_only_contexts,
)
from kdpe_gym.retrieval.synthetic.rendition import FILTERS, apply

TINY = SyntheticConfig(
    seed=3,
    concepts=4,
    chimeras=1,
    images_per_query=1,
    support_images=2,
    image_size=48,
    pairs_per_context=2,
    triples_per_context=1,
    negative_images=2,
    contexts_per_kind=2,
    training_concepts=3,
    training_chimeras=1,
    training_pairs=4,
    training_image_size=40,
)


def _digest(root: Path) -> dict[str, str]:
    return {
        str(path.relative_to(root)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(root.rglob("*"))
        if path.is_file()
    }


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return generate_dataset(tmp_path_factory.mktemp("synthetic") / "ds", TINY, progress=False)


def test_default_plan_has_the_benchmark_sizes() -> None:
    plan = plan_dataset(SyntheticConfig())
    assert len(plan.concepts) == 20 and sum(c.chimeric for c in plan.concepts) == 6
    queries = [row for row in plan.rows if not row.negative]
    pool = {name for row in plan.rows for name in row.gts}
    assert 900 <= len(queries) <= 1100
    assert 2800 <= len(pool) <= 3300
    contexts = {row.context.key for row in queries if row.context is not None}
    assert len(contexts) >= 60
    assert {row.context.kind for row in queries if row.context is not None} == set(KINDS)
    arities = {len(row.concept_ids) for row in queries}
    assert arities == {1, 2, 3}
    # the grid is not biased: every single-concept context applies to 16 of the 20 concepts
    per_context: dict[str, set[int]] = {}
    for row in queries:
        if len(row.concept_ids) == 1:
            per_context.setdefault(row.context.key, set()).update(row.concept_ids)
    assert {len(ids) for ids in per_context.values()} == {16}
    assert len(evaluation_contexts()) == 62


def test_training_set_follows_the_benchmark_premise() -> None:
    """Known contexts, new concepts: training shows every evaluation context but the held-out
    ones, never a test concept, a look-alike of one or a test chimera's pairing; support
    images are shot in rooms no query uses."""
    plan = plan_dataset(SyntheticConfig())
    test_names = {c.name for c in plan.concepts}
    training_names = {name for pair in plan.training for name in pair.concepts}
    assert len(training_names) >= 300 and not training_names & test_names
    shown = {pair.context for pair in plan.training}
    evaluation = {c.label: c for c in evaluation_contexts()}
    held_out = {c.label for c in evaluation.values() if c.key in HELD_OUT_CONTEXTS}
    assert len(HELD_OUT_CONTEXTS) == 8 and len(held_out) == 8
    assert {evaluation[label].kind for label in held_out} == set(KINDS)
    assert not shown & held_out
    assert set(evaluation) - held_out <= shown
    assert {c.label for c in training_contexts()} <= {c.label for c in evaluation.values()} | {
        c.label for c in training_only_contexts()
    }
    assert all("*" not in pair.caption for pair in plan.training)
    assert len(plan.training) == 24000
    assert len({pair.caption for pair in plan.training}) > 0.6 * len(plan.training)
    # positives: the images of one scene; two per scene
    scenes: dict[int, set[tuple[tuple[str, ...], str]]] = {}
    for pair in plan.training:
        scenes.setdefault(pair.scene, set()).add((pair.concepts, pair.context))
    assert len(scenes) == 12000 and all(len(v) == 1 for v in scenes.values())
    by_name = {}
    for job in plan.jobs:
        for concept in job.concepts:
            by_name[concept.name] = concept
    pairings = {frozenset(c.categories) for c in plan.concepts if c.chimeric}
    for name in training_names:
        concept = by_name[name]
        assert not any(resembles(concept, test) for test in plan.concepts)
        assert not concept.chimeric or frozenset(concept.categories) not in pairings
    support_rooms = {room.key for room in SUPPORT_ROOMS}
    query_rooms = {row.context.key for row in plan.rows if row.context is not None}
    assert not support_rooms & query_rooms
    support_jobs = [job for job in plan.jobs if any("support__" in f for f in job.files)]
    assert {job.context.key for job in support_jobs} == support_rooms


def test_captions_are_varied_true_and_say_when_a_flip_is_allowed() -> None:
    concept = design_concepts(np.random.default_rng(1), 1, 0, set())[0]
    colour = concept.part("body").colour
    rng = np.random.default_rng(0)
    kitchen = next(c for c in evaluation_contexts() if c.key == "kitchen")
    texts = {caption(kitchen, [concept], rng) for _ in range(200)}
    assert len(texts) >= 10
    for text in texts:
        assert "in a kitchen" in text and colour in text and concept.categories[0] in text
    left = next(c for c in evaluation_contexts() if c.key == "left")
    assert not flippable(left, caption(left, [concept], rng))
    mirrored = next(c for c in training_only_contexts() if c.key == "mirrored")
    assert not flippable(mirrored, caption(mirrored, [concept], rng))
    assert flippable(kitchen, caption(kitchen, [concept], rng))
    pair = next(c for c in evaluation_contexts() if c.key == "next_to")
    other = design_concepts(np.random.default_rng(2), 1, 0, set())[0]
    two = caption(pair, [concept, other], rng)
    assert " next to " in two and ": its " not in two  # short forms only with two concepts


def test_chimeras_combine_two_categories() -> None:
    concepts = design_concepts(np.random.default_rng(0), 12, 6, set())
    chimeras = [c for c in concepts if c.chimeric]
    assert len(chimeras) == 6
    for concept in chimeras:
        first, second = concept.categories
        assert first != second
        assert concept.part("body").source_category == first
        assert concept.part("top").source_category == second
        coarse, discriminative, rich = concept.descriptions()
        assert coarse == "a toy" and second in discriminative
    for concept in concepts:
        coarse, discriminative, rich = concept.descriptions()
        assert concept.part("body").colour in discriminative
        for role in ROLES:
            assert concept.part(role).noun in rich
    assert len({c.name for c in concepts}) == 12


def test_tiny_dataset_loads_in_the_conconchi_layout(tiny_root: Path) -> None:
    dataset = load_conconchi(tiny_root)
    assert len(dataset.concepts) == 4 and sum(c.chimeric for c in dataset.concepts) == 1
    assert all(len(files) == 2 for files in dataset.support)
    stats = dataset_statistics(dataset)
    assert stats.multi_concept_queries == 5  # 2 transplant + 2 next-to + 1 between
    assert stats.pool_size == stats.queries + 2  # one image per query, two negatives
    assert {len(q.concept_ids) for q in dataset.queries} == {1, 2, 3}
    with Image.open(dataset.pool_paths[0]) as image:
        assert image.size == (48, 48) and image.mode == "RGB"
    manifest = json.loads((tiny_root / "kdpe_gym_synthetic.json").read_text())
    assert manifest["complete"] and manifest["statistics"]["queries"] == stats.queries
    grayscale = [q for q in dataset.queries if q.text == "a grayscale photo of *"]
    pixels = np.asarray(Image.open(dataset.pool_paths[grayscale[0].ground_truth[0]]))
    assert np.array_equal(pixels[..., 0], pixels[..., 1])
    pairs = load_training_pairs(tiny_root)
    assert len(pairs) == 4 and all(p.path.is_file() and "*" not in p.caption for p in pairs)
    with Image.open(pairs[0].path) as image:
        assert image.size == (40, 40)  # training images at their own size
    assert [p.scene for p in pairs] == [0, 0, 1, 1]


def test_same_seed_same_bytes_and_resume(tiny_root: Path, tmp_path: Path) -> None:
    again = generate_dataset(tmp_path / "again", TINY, progress=False)
    expected = _digest(tiny_root)
    assert _digest(again) == expected
    # interrupt: lose some images, the annotations and the completion flag, then resume
    images = sorted((again / "data" / "images").glob("*.png"))
    for path in images[::3]:
        path.unlink()
    (again / "data" / "annotations" / "test.json").unlink()
    manifest = again / "kdpe_gym_synthetic.json"
    manifest.write_text(json.dumps(json.loads(manifest.read_text()) | {"complete": False}))
    assert not is_complete(again)
    generate_dataset(again, TINY, resume=True, progress=False)
    assert _digest(again) == expected


def test_existing_folders_are_protected(tiny_root: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--resume"):
        generate_dataset(tiny_root, TINY, progress=False)
    with pytest.raises(InputError, match="another configuration"):
        generate_dataset(tiny_root, replace(TINY, seed=4), resume=True, progress=False)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="refusing"):
        generate_dataset(foreign, TINY, overwrite=True, progress=False)
    assert (foreign / "notes.txt").is_file()
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["retrieval-data", "--out", str(tiny_root), "--quiet"])
    assert args.func(args) == 2  # one line on stderr, exit status 2


def test_scene_captions_name_the_context_alone_and_default_to_none() -> None:
    """A share of the training images is captioned by its context alone; support rooms never
    are; at the default 0 the captions are the ones drawn without the option."""
    small = SyntheticConfig(training_pairs=2000)
    plain = plan_dataset(small).training
    mixed = plan_dataset(replace(small, scene_captions=0.3)).training
    contexts = {c.label: c for c in (*training_contexts(), *SUPPORT_ROOMS)}
    alone = [p for p in mixed if p.caption == scene_caption(contexts[p.context])]
    assert 0.2 * len(mixed) < len(alone) < 0.35 * len(mixed)
    assert all(contexts[p.context].kind != "support" for p in alone)
    assert all("*" not in p.caption and "  " not in p.caption for p in alone)
    assert [(p.file, p.concepts, p.context) for p in mixed] == [
        (p.file, p.concepts, p.context) for p in plain
    ]
    assert not [p for p in plain if p.caption == scene_caption(contexts[p.context])]
    assert plan_dataset(replace(small, scene_captions=0.0)).training == plain
    beach = next(c for c in evaluation_contexts() if c.label.startswith("* ") and c.arity == 1)
    assert scene_caption(beach) == beach.label[2:]
    assert scene_caption(SUPPORT_ROOMS[0]) is None


def test_bad_configs_are_refused() -> None:
    with pytest.raises(InputError, match="scene_captions"):
        SyntheticConfig(scene_captions=1.0)
    with pytest.raises(InputError, match="chimeras"):
        SyntheticConfig(concepts=4, chimeras=5)
    with pytest.raises(InputError, match="image_size"):
        SyntheticConfig(image_size=8)
    with pytest.raises(InputError, match="coverage"):
        SyntheticConfig(coverage=0.0)


def test_default_root_is_overridable(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("KDPE_GYM_RETRIEVAL_ROOT", str(tmp_path / "here"))
    assert default_dataset_root() == tmp_path / "here"
    monkeypatch.delenv("KDPE_GYM_RETRIEVAL_ROOT")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert default_dataset_root() == tmp_path / "cache" / "kdpe_gym" / "retrieval" / "synthetic-v0"


def test_rendition_filters_keep_shape_and_type() -> None:
    image = np.random.default_rng(0).integers(0, 256, size=(40, 40, 3), dtype=np.uint8)
    for name in FILTERS:
        out = apply(name, image)
        assert out.shape == image.shape and out.dtype == np.uint8
        assert np.array_equal(out, apply(name, image))
    assert not np.array_equal(apply("blur", image), image)
    with pytest.raises(ValueError, match="unknown rendition"):
        apply("watercolour", image)


def test_ensure_default_dataset_generates_once(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from kdpe_gym.retrieval.synthetic import cache

    monkeypatch.setenv("KDPE_GYM_RETRIEVAL_ROOT", str(tmp_path / "default"))
    monkeypatch.setattr(cache, "SyntheticConfig", lambda: replace(TINY, training_pairs=0))
    root = cache.ensure_default_dataset(progress=False)
    assert root == tmp_path / "default" and is_complete(root)
    stamp = (root / "kdpe_gym_synthetic.json").stat().st_mtime_ns
    assert cache.ensure_default_dataset(progress=False) == root
    assert (root / "kdpe_gym_synthetic.json").stat().st_mtime_ns == stamp  # not regenerated


def test_validation_set_scores_an_embedder(tiny_root: Path) -> None:
    from kdpe_gym.retrieval.embedders.model import CompactDualEncoder
    from kdpe_gym.retrieval.embedders.presets import get_preset
    from kdpe_gym.retrieval.embedders.validation import load_validation_set, validation_scores

    config = get_preset("tiny").model
    data = load_validation_set(tiny_root, config.image_size, shots=2, progress=False)
    assert data.pool.shape[1:] == (3, config.image_size, config.image_size)
    assert data.support.shape[:2] == (4, 2)
    assert all("*" not in text for text in data.described + data.contexts)
    model = CompactDualEncoder(config).eval()
    with torch.no_grad():
        scores = validation_scores(model, data)
    assert set(scores) == {"mAP_text", "mAP_image", "mAP_context", "score"}
    assert all(0.0 < value <= 1.0 for value in scores.values())
    with pytest.raises(InputError, match="support images"):
        load_validation_set(tiny_root, config.image_size, shots=3, progress=False)
