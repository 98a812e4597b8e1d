"""The ConCon-Chi layout loader: records, pool semantics, whole-dataset validation errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.datasets import (
    ImagePool,
    dataset_statistics,
    load_conconchi,
    load_image,
    load_support_rows,
)

CONCEPTS = [
    {"concepts": "BIRDYER", "coarse": "a toy", "discriminative": "a bird-dryer", "rich": "r1"},
    {"concepts": "mug", "coarse": "a mug", "discriminative": "a red mug", "rich": "r2"},
    {"concepts": "lamp", "coarse": "a lamp", "discriminative": "a blue lamp", "rich": "r3"},
]


def _row(label: str, concepts: list[int], gts: list[str], extra: list[str] | None = None,
         kind: Any = "view", env: str = "home") -> dict[str, Any]:  # fmt: skip
    return {"LABEL": label, "CONCEPTS": concepts, "GTS": gts, "ADDITIONAL GTS": extra or [],
            "KIND": kind, "ENV": env}  # fmt: skip


def _write(root: Path, train: dict[str, Any], test: dict[str, Any], images: list[str]) -> Path:
    (root / "data" / "annotations").mkdir(parents=True, exist_ok=True)
    (root / "data" / "images").mkdir(parents=True, exist_ok=True)
    for index, name in enumerate(images):
        path = root / "data" / "images" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(np.full((12, 20, 3), index * 10, np.uint8)).save(path)
    (root / "data" / "annotations" / "train.json").write_text(json.dumps(train))
    (root / "data" / "annotations" / "test.json").write_text(json.dumps(test))
    return root


def _train(concepts: Any = CONCEPTS) -> dict[str, Any]:
    return {"concepts": concepts, "max_gts": 2, "max_concepts": 1, "data": [
        _row("a photo of *", [0], ["s0a.png", "s0b.png"], kind="support"),
        _row("a photo of *", [1], ["s1a.png"], kind="support"),
        _row("a photo of *", [1], ["s1b.png"], kind="support"),
        _row("a photo of *", [2], ["s2a.png", "s2b.png"], kind="support"),
    ]}  # fmt: skip


def _test(rows: list[dict[str, Any]] | None = None, concepts: Any = CONCEPTS) -> dict[str, Any]:
    rows = rows if rows is not None else [
        _row("* seen from behind", [0], ["q0.png", "q1.png"], ["s0a.png"]),
        _row("* next to *", [1, 2], ["q2.png"], ["q3.png"], kind=["interaction_concept"]),
        _row("* next to *", [2, 1], ["q3.png"], ["q2.png"], kind=["interaction_concept"]),
        _row("", [], ["n0.png", "q0.png"], kind="negative"),
        _row("* in a kitchen", [1], ["sub/q4.png"], kind="recontextualization"),
    ]  # fmt: skip
    return {"concepts": concepts, "max_gts": 3, "max_concepts": 2, "data": rows}


IMAGES = ["s0a.png", "s0b.png", "s1a.png", "s1b.png", "s2a.png", "s2b.png",
          "q0.png", "q1.png", "q2.png", "q3.png", "n0.png", "sub/q4.png"]  # fmt: skip


@pytest.fixture
def dataset_root(tmp_path: Path) -> Path:
    return _write(tmp_path / "ccc", _train(), _test(), IMAGES)


def test_records_and_pool_semantics(dataset_root: Path) -> None:
    dataset = load_conconchi(dataset_root)
    assert [c.name for c in dataset.concepts] == ["BIRDYER", "mug", "lamp"]
    assert dataset.concepts[0].chimeric and not dataset.concepts[1].chimeric  # real ConCon-Chi name
    assert dataset.concepts[1].description("discriminative") == "a red mug"
    assert dataset.support == (
        ("s0a.png", "s0b.png"),
        ("s1a.png", "s1b.png"),
        ("s2a.png", "s2b.png"),
    )
    # the pool: every GTS of test.json in row order, each once, negatives included
    assert dataset.pool_files == ("q0.png", "q1.png", "q2.png", "q3.png", "n0.png", "sub/q4.png")
    assert len(dataset.queries) == 4  # the negative row is no query
    first, pair, mirrored, kitchen = dataset.queries
    assert first.ground_truth == (0, 1)  # s0a.png (ADDITIONAL GTS) is outside the pool
    assert first.kinds == ("view",) and first.row == 0 and not first.is_multi_concept
    assert pair.concept_ids == (1, 2) and pair.is_multi_concept and pair.ground_truth == (2, 3)
    assert mirrored.ground_truth == (2, 3)
    assert kitchen.row == 4 and kitchen.ground_truth == (5,)
    assert dataset.kinds == ("interaction_concept", "recontextualization", "view")
    assert dataset.support_paths(0)[0] == dataset_root / "data" / "images" / "s0a.png"


def test_concept_table_as_columns(tmp_path: Path) -> None:
    columns = {key: [c[key] for c in CONCEPTS] for key in CONCEPTS[0]}
    columns["chimeric"] = [False, True, False]
    root = _write(tmp_path / "ccc", _train(columns), _test(concepts=columns), IMAGES)
    dataset = load_conconchi(root)
    assert [c.name for c in dataset.concepts] == ["BIRDYER", "mug", "lamp"]
    assert [c.chimeric for c in dataset.concepts] == [False, True, False]  # the column wins


def test_image_pool_is_lazy_and_indexable(dataset_root: Path) -> None:
    dataset = load_conconchi(dataset_root)
    pool = ImagePool(dataset)
    assert len(pool) == 6 and pool.files == dataset.pool_files
    image = pool[1]
    assert image.shape == (12, 20, 3) and image.dtype == np.uint8 and int(image[0, 0, 0]) == 70
    assert pool.load(1, size=8).shape == (8, 8, 3)
    assert load_image(pool.paths[0], 5).shape == (5, 5, 3)
    assert ImagePool(load_conconchi(dataset_root)).identity == pool.identity


def test_statistics(dataset_root: Path) -> None:
    stats = dataset_statistics(load_conconchi(dataset_root))
    assert stats.concepts == 3 and stats.chimeric_concepts == 1
    assert stats.queries == 4 and stats.multi_concept_queries == 2
    assert stats.contexts == 3 and stats.pool_size == 6
    assert stats.images_per_query == pytest.approx((2 + 2 + 2 + 1) / 4)
    # contexts per concept: BIRDYER 1, mug 2, lamp 1; concepts per context: 1, 2, 1
    assert stats.contexts_per_concept == pytest.approx(4 / 3)
    assert stats.concepts_per_context == pytest.approx(4 / 3)
    assert "| 3 (1) |" in stats.markdown()
    assert json.dumps(stats.as_dict())


def test_support_rows(dataset_root: Path) -> None:
    rows = load_support_rows(dataset_root)
    assert [row.concept_id for row in rows] == [0, 1, 1, 2]
    assert rows[0].images == ("s0a.png", "s0b.png") and rows[0].text == "a photo of *"


def _message(root: Path) -> str:
    with pytest.raises(InputError) as error:
        load_conconchi(root)
    return str(error.value)


def test_every_problem_is_reported_with_its_row(tmp_path: Path) -> None:
    rows = [
        _row("* seen from behind", [0], ["q0.png", "gone.png"]),       # row 0: missing image
        _row("* next to *", [1], ["q2.png"]),                            # row 1: 2 '*', 1 concept
        _row("* in a kitchen", [7], ["q3.png"]),                         # row 2: unknown id
        _row("* upside down", [1], [], ["elsewhere.png"]),               # row 3: empty GT
    ]  # fmt: skip
    root = _write(tmp_path / "bad", _train(), _test(rows), IMAGES)
    message = _message(root)
    assert "test.json row 0" in message and "gone.png" in message
    assert "test.json row 1" in message and "2 '*'" in message
    assert "test.json row 2" in message and "unknown concept id" in message
    assert "test.json row 3: no ground-truth image in the pool" in message
    assert "(4 problems)" in message


def test_empty_ground_truth_names_the_row(tmp_path: Path) -> None:
    rows = [
        _row("* seen from behind", [0], ["q0.png"]),
        _row("* upside down", [1], [], ["elsewhere.png"]),
    ]
    root = _write(tmp_path / "bad", _train(), _test(rows), IMAGES)
    assert "test.json row 1: no ground-truth image in the pool" in _message(root)


def test_support_split_problems(tmp_path: Path) -> None:
    train = _train()
    train["data"][1]["CONCEPTS"] = [1, 2]
    train["data"][1]["LABEL"] = "* and *"
    train["data"].pop(3)  # lamp loses its support images
    root = _write(tmp_path / "bad", train, _test(), IMAGES)
    message = _message(root)
    assert "train.json row 1: a support row must hold exactly one concept" in message
    assert "concept 2 (lamp) has no images" in message


def test_concept_tables_must_agree(tmp_path: Path) -> None:
    other = [dict(c) for c in CONCEPTS]
    other[0], other[1] = other[1], other[0]
    root = _write(tmp_path / "bad", _train(), _test(concepts=other), IMAGES)
    assert "different concept tables" in _message(root)


def test_missing_files(tmp_path: Path, dataset_root: Path) -> None:
    with pytest.raises(MissingInputError, match="retrieval-data"):
        load_conconchi(tmp_path / "nothing")
    with pytest.raises(MissingInputError, match="splits present: test, train"):
        load_conconchi(dataset_root, split="val")
    (dataset_root / "data" / "annotations" / "test.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_conconchi(dataset_root)


def test_missing_keys_are_named(tmp_path: Path) -> None:
    rows = [{"LABEL": "* x", "CONCEPTS": [0], "GTS": ["q0.png"]}]
    root = _write(tmp_path / "bad", _train(), _test(rows), IMAGES)
    message = _message(root)
    assert "test.json row 0: missing 'ADDITIONAL GTS', 'KIND', 'ENV'" in message
