"""Personalization methods: the baselines, the learned token and the α sweep, through the env."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from PIL import Image
from torch.nn import functional as F

import kdpe_gym  # noqa: F401 - registers the env ids
from kdpe_gym.contracts.agent import Agent, AgentContext
from kdpe_gym.errors import InputError
from kdpe_gym.retrieval import methods
from kdpe_gym.retrieval.embedders.compact import CompactEmbedder
from kdpe_gym.retrieval.embedders.model import CompactDualEncoder, DualEncoderConfig
from kdpe_gym.retrieval.embedders.presets import get_preset
from kdpe_gym.retrieval.embedders.training import CaptionedImages, train_embedder
from kdpe_gym.retrieval.methods.agents import (
    ImageTextMethod,
    MeanImageMethod,
    TextDescriptionMethod,
)
from kdpe_gym.retrieval.methods.alpha_sweep import (
    alpha_sweep,
    context_only_drop,
    run_episode,
    sweep_markdown,
    write_sweep,
)
from kdpe_gym.retrieval.methods.concept_tokens import (
    TokenConfig,
    encode_with_tokens,
    learn_concept_tokens,
)
from kdpe_gym.retrieval.methods.prompts import context_only, substitute
from kdpe_gym.retrieval.metrics import query_metrics
from tests.retrieval.test_embedders import tiny_open_clip  # noqa: F401  (fixture)

ENV_ID = "kdpe_gym/PersonalizedRetrieval-v0"
COLOURS = {"red": (220, 30, 30), "green": (30, 200, 40), "blue": (30, 40, 220)}
SIZE = 32


def _square(rng: np.random.Generator, colours: list[tuple[int, int, int]]) -> np.ndarray:
    image = rng.integers(0, 50, (SIZE, SIZE, 3), dtype=np.uint8)
    for i, colour in enumerate(colours):
        top, left = rng.integers(0, 6, 2)
        left = left + i * (SIZE // 2)
        image[top : top + 14, left : left + 12] = colour
    return image


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory) -> Path:
    """Three coloured-square concepts in ConCon-Chi's layout: 3 support images each, single-
    and two-concept queries, negatives."""
    root = tmp_path_factory.mktemp("conconchi")
    images = root / "data" / "images"
    images.mkdir(parents=True)
    annotations = root / "data" / "annotations"
    annotations.mkdir()
    rng = np.random.default_rng(0)
    names = list(COLOURS)

    def write(name: str, colours: list[str]) -> str:
        Image.fromarray(_square(rng, [COLOURS[c] for c in colours])).save(images / name)
        return name

    concepts = [
        {
            "concepts": name.upper(),
            "coarse": "a square",
            "discriminative": f"a {name} square",
            "rich": f"a small {name} square on a dark floor",
        }
        for name in names
    ]
    train_rows = [
        {
            "LABEL": "*",
            "CONCEPTS": [i],
            "GTS": [write(f"support_{name}_{j}.png", [name]) for j in range(3)],
            "ADDITIONAL GTS": [],
            "KIND": "support",
            "ENV": "studio",
        }
        for i, name in enumerate(names)
    ]
    test_rows = [
        {
            "LABEL": "* on a dark floor",
            "CONCEPTS": [i],
            "GTS": [write(f"test_{name}_{j}.png", [name]) for j in range(2)],
            "ADDITIONAL GTS": [],
            "KIND": "view",
            "ENV": "studio",
        }
        for i, name in enumerate(names)
    ]
    test_rows.append(
        {
            "LABEL": "* beside *",
            "CONCEPTS": [0, 2],
            "GTS": [write(f"pair_{j}.png", ["red", "blue"]) for j in range(2)],
            "ADDITIONAL GTS": [],
            "KIND": "interaction",
            "ENV": "studio",
        }
    )
    test_rows.append(
        {
            "LABEL": "",
            "CONCEPTS": [],
            "GTS": [write(f"negative_{j}.png", []) for j in range(2)],
            "ADDITIONAL GTS": [],
            "KIND": "negative",
            "ENV": "studio",
        }
    )
    for split, rows in (("train", train_rows), ("test", test_rows)):
        content = {"concepts": concepts, "max_gts": 2, "max_concepts": 2, "data": rows}
        (annotations / f"{split}.json").write_text(json.dumps(content))
    return root


@pytest.fixture(scope="module")
def embedder_spec(tmp_path_factory) -> str:
    """A tiny compact embedder trained for a few steps on coloured squares."""
    rng = np.random.default_rng(1)
    names = list(COLOURS)
    images = [_square(rng, [COLOURS[names[i % 3]]]) for i in range(24)]
    captions = [f"a {names[i % 3]} square on a dark floor" for i in range(24)]
    preset = get_preset("tiny").with_overrides(steps=20, batch_size=12)
    out = tmp_path_factory.mktemp("embedder") / "tiny"
    train_embedder(CaptionedImages(images, captions), preset, out, progress=False)
    _train_mappings(str(out), rng)
    return str(out)


def _train_mappings(spec: str, rng: np.random.Generator) -> None:
    """The three mapping networks, a few steps each, in the embedder's default folder."""
    from kdpe_gym.retrieval.methods.mapping import MappingConfig, default_mapping_dir, train_mapping
    from kdpe_gym.retrieval.methods.resources import shared_embedder

    embedder = shared_embedder(spec)
    names = list(COLOURS)
    images = [_square(rng, [COLOURS[names[i % 3]]]) for i in range(24)]
    embeddings = embedder.encode_images(images)
    concepts = [i % 3 for i in range(24)]
    for style in ("pic2word", "searle", "palavra"):
        config = MappingConfig.for_style(style, steps=4, batch_size=3, hidden=16)
        train_mapping(
            embedder, embeddings, concepts, list(range(24)), config,
            default_mapping_dir(spec, style), embedder_spec=spec, progress=False,
        )  # fmt: skip


def make_env(root: Path, shots: int = 2):
    return gym.make(ENV_ID, root=str(root), shots=shots, image_size=SIZE)


BUILDERS = (
    "build_text_coarse",
    "build_text_discriminative",
    "build_text_rich",
    "build_image",
    "build_image_text",
    "build_token",
    "build_pic2word",
    "build_searle",
    "build_palavra",
)


@pytest.mark.parametrize("builder", BUILDERS)
def test_every_method_runs_a_full_episode_through_gym_make(tiny_dataset, embedder_spec, builder):
    context = AgentContext(
        method=builder.removeprefix("build_"),
        artifact=embedder_spec,
        options={"token_steps": 5, "refine_steps": 3},
    )
    agent = getattr(methods, builder)(context)
    assert isinstance(agent, Agent)
    env = make_env(tiny_dataset)
    observation, info = env.reset(seed=3)
    agent.reset(seed=3, info=info)
    scores = agent.act(observation)
    assert scores.dtype == np.float32 and scores.shape == env.action_space.shape
    assert np.all(np.isfinite(scores))
    action, state = agent.predict(observation)
    assert np.array_equal(action, scores) and state is None
    final = run_episode(env, agent, seed=3)
    assert final["queries"] == 4
    assert 0.0 <= final["mAP"] <= 1.0 and 0.0 <= final["mRR"] <= 1.0
    stats = agent.episode_stats()
    json.dumps(stats)
    assert "pool_embedding_s" in stats
    # Same seed, same episode: the same result.
    assert run_episode(env, agent, seed=3)["mAP"] == final["mAP"]
    env.close()


def test_methods_read_character_code_queries_as_text(tiny_dataset, embedder_spec):
    """``text_encoding="codes"`` (the mode SB3's checker accepts) scores exactly as ``"text"``."""
    context = AgentContext(method="text-discriminative", artifact=embedder_spec)
    agent = methods.build_text_discriminative(context)
    scores = {}
    for encoding in ("codes", "text"):
        env = gym.make(ENV_ID, root=str(tiny_dataset), shots=2, image_size=SIZE,
                       text_encoding=encoding)  # fmt: skip
        observation, info = env.reset(seed=3)
        agent.reset(seed=3, info=info)
        scores[encoding] = agent.act(observation)
        env.close()
    assert np.array_equal(scores["text"], scores["codes"])
    with pytest.raises(InputError, match="names no charset"):
        agent.act({**observation, "query": np.zeros(4, np.int64)})  # text-mode reset, codes obs


def test_scores_follow_each_methods_definition(tiny_dataset, embedder_spec):
    from kdpe_gym.retrieval.methods.resources import shared_embedder

    embedder = shared_embedder(embedder_spec)
    env = make_env(tiny_dataset, shots=3)
    observation, info = env.reset(seed=0)
    pool = embedder.encode_images([info["pool"][i] for i in range(len(info["pool"]))])
    concept_ids = tuple(int(c) for c in observation["concept_ids"] if c >= 0)
    text = observation["query"]
    support = observation["support_images"]
    prototypes = F.normalize(
        torch.stack(
            [embedder.encode_images(list(support[c])).mean(dim=0) for c in range(len(support))]
        ),
        dim=-1,
    )
    image_query = F.normalize(prototypes[list(concept_ids)].mean(dim=0), dim=-1)
    context_query = embedder.encode_texts([context_only(text)])[0]
    concepts = info["concepts"]
    described = substitute(text, [concepts[c].discriminative for c in concept_ids])
    expected = {
        "text": pool @ embedder.encode_texts([described])[0],
        "image": pool @ image_query,
        "alpha0": pool @ image_query,
        "alpha1": pool @ context_query,
        "alpha_half": pool @ F.normalize(0.5 * image_query + 0.5 * context_query, dim=-1),
    }
    agents = {
        "text": TextDescriptionMethod(embedder, "discriminative", embedder_key=embedder_spec),
        "image": MeanImageMethod(embedder, embedder_key=embedder_spec),
        "alpha0": ImageTextMethod(embedder, alpha=0.0, embedder_key=embedder_spec),
        "alpha1": ImageTextMethod(embedder, alpha=1.0, embedder_key=embedder_spec),
        "alpha_half": ImageTextMethod(embedder, alpha=0.5, embedder_key=embedder_spec),
    }
    for name, agent in agents.items():
        agent.reset(seed=0, info=info)
        np.testing.assert_allclose(agent.act(observation), expected[name].numpy(), atol=1e-5)
    env.close()


def test_prompt_rewriting():
    assert (
        substitute("* beside *", ["a red cube", "a blue ball"]) == "a red cube beside a blue ball"
    )
    assert substitute("*'s hat", ["the robot"]) == "the robot's hat"
    assert context_only("a photo of * wearing   sunglasses") == "a photo of wearing sunglasses"
    with pytest.raises(InputError, match="2 '\\*'"):
        substitute("* beside *", ["one"])


def test_methods_reject_bad_use(tiny_dataset, embedder_spec):
    with pytest.raises(InputError, match="needs an embedder"):
        methods.build_image(AgentContext(method="image"))
    from_option = methods.build_image(
        AgentContext(method="image", options={"embedder": embedder_spec})
    )
    agent = methods.build_image(AgentContext(method="image", artifact=embedder_spec))
    assert from_option.embedder is agent.embedder
    env = make_env(tiny_dataset)
    observation, info = env.reset(seed=0)
    with pytest.raises(InputError, match="reset"):
        agent.act(observation)
    with pytest.raises(InputError, match="reset info"):
        agent.reset(seed=0, info=None)
    agent.reset(seed=0, info=info)
    bad = dict(observation, query="no placeholder here")
    with pytest.raises(InputError, match="'\\*'"):
        agent.act(bad)
    with pytest.raises(InputError, match="alpha"):
        methods.build_image_text(
            AgentContext(method="image-text", artifact=embedder_spec, options={"alpha": 1.5})
        )
    env.close()


def test_alpha_sweep_through_the_env_and_its_report(tiny_dataset, embedder_spec, tmp_path):
    env = make_env(tiny_dataset)
    rows = alpha_sweep(embedder_spec, alphas=(0.0, 0.5, 1.0), seed=0, env=env)
    assert [row["alpha"] for row in rows] == [0.0, 0.5, 1.0]
    for row in rows:
        assert 0.0 <= row["mAP"] <= 1.0
    # α = 0 is the image method, over the same episode.
    image = methods.build_image(AgentContext(method="image", artifact=embedder_spec))
    assert math.isclose(rows[0]["mAP"], run_episode(env, image, seed=0)["mAP"], rel_tol=1e-12)
    drop = context_only_drop(rows)
    peak = max(row["mAP"] for row in rows)
    assert math.isclose(drop, (peak - rows[-1]["mAP"]) / peak)
    written = write_sweep({"tiny": rows}, tmp_path)
    assert [p.name for p in written] == ["alpha_sweep.json", "alpha_sweep.md", "alpha_sweep.png"]
    assert all(p.stat().st_size > 0 for p in written)
    table = sweep_markdown({"tiny": rows})
    assert "| 0.5 |" in table and "context only" in table
    with pytest.raises(InputError):
        alpha_sweep(embedder_spec, alphas=(1.5,), env=env)
    env.close()


# --- The learned token on held-out views (a tiny case with a controlled image space) --------

VECTOR = 8


class VectorImageEmbedder(CompactEmbedder):
    """Images that *are* their embedding: the first pixel row encodes a vector. The text side is
    a real (randomly initialised) compact text tower, which is what the token is optimised in."""

    def encode_images(self, images):
        row = np.stack(images)[:, 0, :VECTOR, 0].astype(np.float32)
        return F.normalize(torch.from_numpy(row / 25.5 - 5.0), dim=-1)


def vector_image(vector: np.ndarray) -> np.ndarray:
    image = np.zeros((1, VECTOR, 3), np.uint8)
    image[0, :, 0] = np.clip(np.round((vector + 5.0) * 25.5), 0, 255)
    return image


@pytest.fixture(scope="module")
def vector_embedder() -> VectorImageEmbedder:
    config = DualEncoderConfig(
        embed_dim=VECTOR,
        image_size=4,
        image_channels=(4,),
        stem_channels=4,
        context_length=16,
        text_width=32,
        text_layers=1,
        text_heads=2,
    )
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        model = CompactDualEncoder(config)
    return VectorImageEmbedder(model)


def held_out_views_case(seed: int, concepts: int = 4, views: int = 6):
    """Concept c in view v looks like ``a_c + u_v``; every support shows views 0 and 1 (shared
    by all concepts, like one photo shoot), the pool shows every concept in every view, and a
    query's ground truth is its concept in the *held-out* views 2..5 (its own support views
    are left out of its pool)."""
    rng = np.random.default_rng(seed)
    looks = rng.normal(size=(concepts, VECTOR))
    looks /= np.linalg.norm(looks, axis=1, keepdims=True)
    nuisance = rng.normal(size=(views, VECTOR)) / np.sqrt(VECTOR) * 1.5
    support = [[vector_image(looks[c] + nuisance[v]) for v in (0, 1)] for c in range(concepts)]
    pool = [
        (c, v, vector_image(looks[c] + nuisance[v])) for c in range(concepts) for v in range(views)
    ]
    return support, pool


def test_learned_token_beats_the_mean_image_on_held_out_views(vector_embedder):
    image_ap, token_ap = [], []
    for seed in range(4):
        support, pool = held_out_views_case(seed)
        count = len(support)
        support_embeddings = vector_embedder.encode_images(
            [image for views in support for image in views]
        ).reshape(count, 2, -1)
        pool_embeddings = vector_embedder.encode_images([image for _, _, image in pool])
        owners = np.array([c for c, _, _ in pool])
        held_out = np.array([v >= 2 for _, v, _ in pool])
        learned = learn_concept_tokens(
            vector_embedder, support_embeddings, None, TokenConfig(steps=80)
        )
        assert learned.losses[-1] < learned.losses[0]
        for c in range(count):
            keep = np.flatnonzero(held_out | (owners != c))
            truth = tuple(np.flatnonzero(owners[keep] == c).tolist())
            image_query = F.normalize(support_embeddings[c].mean(dim=0), dim=-1)
            token_query = encode_with_tokens(vector_embedder, "a photo of *", [c], learned.vectors)
            image_ap.append(
                query_metrics((pool_embeddings[keep] @ image_query).numpy(), truth)["AP"]
            )
            token_ap.append(
                query_metrics((pool_embeddings[keep] @ token_query).numpy(), truth)["AP"]
            )
    assert np.mean(token_ap) > np.mean(image_ap) + 0.05, (np.mean(token_ap), np.mean(image_ap))


def test_token_learning_is_deterministic_and_uses_the_manifold(vector_embedder):
    support, _ = held_out_views_case(0, concepts=3)
    embeddings = vector_embedder.encode_images([i for views in support for i in views])
    embeddings = embeddings.reshape(3, 2, -1)
    before = torch.random.get_rng_state()
    first = learn_concept_tokens(vector_embedder, embeddings, None, TokenConfig(steps=10))
    again = learn_concept_tokens(vector_embedder, embeddings, None, TokenConfig(steps=10))
    assert torch.equal(before, torch.random.get_rng_state())
    assert torch.equal(first.vectors, again.vectors) and first.losses == again.losses
    assert len(first.losses) == 11
    table = vector_embedder.token_embedding_table()

    def nearest_distance(vectors: torch.Tensor) -> float:
        return float(torch.cdist(vectors, table).min(dim=1).values.mean())

    free = learn_concept_tokens(
        vector_embedder, embeddings, None, TokenConfig(steps=40, manifold_weight=0.0)
    )
    held = learn_concept_tokens(
        vector_embedder, embeddings, None, TokenConfig(steps=40, manifold_weight=50.0)
    )
    assert nearest_distance(held.vectors) < nearest_distance(free.vectors)
    coarse = learn_concept_tokens(
        vector_embedder, embeddings, ["a square", "a ball", "a cube"], TokenConfig(steps=0)
    )
    square = vector_embedder.tokenizer.tokenize(["square"])[0, 1]
    a = vector_embedder.tokenizer.tokenize(["a"])[0, 1]
    assert torch.allclose(coarse.vectors[0], table[[int(a), int(square)]].mean(dim=0))
    with pytest.raises(InputError, match="exactly one"):
        TokenConfig(templates=("no placeholder",))
    with pytest.raises(InputError, match="support embeddings"):
        learn_concept_tokens(vector_embedder, embeddings[0])


def test_example_pictures_and_commands(tiny_dataset, embedder_spec, tmp_path, capsys):
    import argparse

    from kdpe_gym.cli import COMMAND_MODULES
    from kdpe_gym.retrieval.methods import commands
    from kdpe_gym.retrieval.methods.examples import collect_examples, plot_examples

    env = make_env(tiny_dataset)
    agent = methods.build_image(AgentContext(method="image", artifact=embedder_spec))
    examples = collect_examples(env, agent, seed=0, count=3, top=4)
    assert len(examples) == 3
    assert len({(e.text, e.concept_names) for e in examples}) == 3
    for example in examples:
        assert len(example.ranked) == 4 and example.ground_truth
        assert len(example.support) == example.text.count("*")
    _, info = env.reset(seed=0)
    picture = plot_examples(examples, info["pool"], tmp_path / "examples.png")
    assert picture.stat().st_size > 0
    env.close()

    assert commands.__name__ in COMMAND_MODULES
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    common = ["--embedder", embedder_spec, "--root", str(tiny_dataset), "--shots", "2", "--quiet"]
    args = parser.parse_args(
        ["retrieval-alpha-sweep", *common, "--alphas", "0,1", "--out", str(tmp_path / "sweep")]
    )
    assert args.func(args) == 0
    assert "| 1.0 |" in capsys.readouterr().out
    assert (tmp_path / "sweep" / "alpha_sweep.png").exists()
    args = parser.parse_args(
        [
            "retrieval-examples",
            *common,
            "--method",
            "text-rich",
            "--count",
            "2",
            "--out",
            str(tmp_path / "ex.png"),
        ]
    )
    assert args.func(args) == 0
    assert (tmp_path / "ex.png").stat().st_size > 0


def test_examples_refuse_an_out_that_is_no_image_file(
    tiny_dataset, embedder_spec, tmp_path, capsys
):
    from tests.refusals import refused

    out = tmp_path / "examples"
    argv = ["retrieval-examples", "--embedder", embedder_spec, "--root", str(tiny_dataset)]
    line = refused([*argv, "--out", str(out)], capsys)
    assert "must be an image file ending in .png" in line
    assert not out.exists()


def test_mapping_networks_are_seeded_and_tied_to_their_embedder(embedder_spec, tmp_path):
    from safetensors.torch import load_file

    from kdpe_gym.retrieval.methods.mapping import (
        MappingConfig,
        default_mapping_dir,
        load_mapping,
        train_mapping,
    )
    from kdpe_gym.retrieval.methods.resources import shared_embedder

    embedder = shared_embedder(embedder_spec)
    embeddings = F.normalize(
        torch.randn(12, embedder.embed_dim, generator=torch.Generator().manual_seed(0)), dim=-1
    )
    config = MappingConfig.for_style("searle", steps=3, batch_size=4, hidden=8)
    assert config.regularizer_weight == 0.5
    state = torch.random.get_rng_state()
    first = train_mapping(embedder, embeddings, [0] * 6 + [1] * 6, list(range(12)), config,
                          tmp_path / "a", progress=False)  # fmt: skip
    assert torch.equal(state, torch.random.get_rng_state())  # the global RNG is untouched
    second = train_mapping(embedder, embeddings, [0] * 6 + [1] * 6, list(range(12)), config,
                           tmp_path / "b", progress=False)  # fmt: skip
    weights = [load_file(str(folder / "mapping.safetensors")) for folder in (first, second)]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    with pytest.raises(InputError, match="--overwrite"):
        train_mapping(embedder, embeddings, [0] * 12, list(range(12)), config, first,
                      progress=False)  # fmt: skip
    mapping = load_mapping(first, embedder)
    tokens = mapping.network(embeddings[:3])
    scale = float(embedder.token_embedding_table()[embedder.vocabulary_ids()].norm(dim=1).mean())
    assert torch.allclose(tokens.norm(dim=1), torch.full((3,), scale), rtol=1e-4)
    with pytest.raises(InputError, match="train-mapping"):
        load_mapping(tmp_path / "none", embedder)
    with pytest.raises(InputError, match="unknown mapping style"):
        MappingConfig(style="clip")
    assert default_mapping_dir(embedder_spec, "palavra").parent.name == "mappings"


def test_palavra_refinement_uses_only_the_concepts_own_images(embedder_spec):
    from kdpe_gym.retrieval.methods.concept_tokens import DEFAULT_TEMPLATES
    from kdpe_gym.retrieval.methods.mapping import RefineConfig, prompt_embeddings, refine_token
    from kdpe_gym.retrieval.methods.resources import shared_embedder

    embedder = shared_embedder(embedder_spec)
    rng = np.random.default_rng(4)
    support = embedder.encode_images([_square(rng, [COLOURS["red"]]) for _ in range(3)])
    start = embedder.token_embedding_table()[embedder.vocabulary_ids()].mean(dim=0)
    refined = refine_token(
        embedder, start, support, "a square", DEFAULT_TEMPLATES, RefineConfig(steps=20)
    )
    again = refine_token(
        embedder, start, support, "a square", DEFAULT_TEMPLATES, RefineConfig(steps=20)
    )
    assert torch.equal(refined, again)
    before = (support @ prompt_embeddings(embedder, "a photo of *", start[None]).T).mean()
    after = (support @ prompt_embeddings(embedder, "a photo of *", refined[None]).T).mean()
    assert after > before
    assert torch.equal(
        refine_token(
            embedder, start, support, "a square", DEFAULT_TEMPLATES, RefineConfig(steps=0)
        ),
        start,
    )


def test_train_mapping_command_reads_the_pretraining_pairs(tmp_path, capsys):
    from kdpe_gym.cli import main
    from kdpe_gym.retrieval.synthetic import SyntheticConfig, generate_dataset

    config = SyntheticConfig(
        seed=5, concepts=3, chimeras=1, images_per_query=1, support_images=2, image_size=32,
        pairs_per_context=1, triples_per_context=1, negative_images=1, contexts_per_kind=1,
        training_concepts=6, training_chimeras=1, training_pairs=24, training_image_size=32,
    )  # fmt: skip
    root = generate_dataset(tmp_path / "data", config, progress=False)
    preset = get_preset("tiny").with_overrides(steps=2)
    embedder = tmp_path / "emb"
    from kdpe_gym.retrieval.embedders.pairs import load_caption_pairs

    train_embedder(load_caption_pairs(root, preset.model.image_size, progress=False), preset,
                   embedder, progress=False)  # fmt: skip
    argv = ["train-mapping", "--embedder", str(embedder), "--data", str(root), "--style",
            "pic2word", "--steps", "2", "--batch-size", "4", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    assert "mapping complete" in capsys.readouterr().out
    assert (embedder / "mappings" / "pic2word" / "mapping.json").is_file()
    assert main(argv) == 2
    assert "--overwrite" in capsys.readouterr().err


@pytest.mark.parametrize(
    "builder", ["build_pic2word", "build_searle", "build_palavra", "build_token"]
)
def test_token_methods_run_with_an_open_clip_embedder(
    tiny_dataset,
    tiny_open_clip,  # noqa: F811
    tmp_path,
    builder,
):
    from kdpe_gym.retrieval.methods.mapping import MappingConfig, train_mapping
    from kdpe_gym.retrieval.methods.resources import shared_embedder

    embedder = shared_embedder(tiny_open_clip)
    rng = np.random.default_rng(7)
    names = list(COLOURS)
    embeddings = embedder.encode_images([_square(rng, [COLOURS[names[i % 3]]]) for i in range(12)])
    style = builder.removeprefix("build_")
    if style != "token":
        config = MappingConfig.for_style(style, steps=2, batch_size=3, hidden=8)
        train_mapping(embedder, embeddings, [i % 3 for i in range(12)], list(range(12)), config,
                      tmp_path / style, embedder_spec=tiny_open_clip, progress=False)  # fmt: skip
    options = {"mappings": str(tmp_path), "token_steps": 2, "refine_steps": 2}
    agent = getattr(methods, builder)(AgentContext(style, tiny_open_clip, options=options))
    final = run_episode(make_env(tiny_dataset), agent, seed=1)
    assert final["queries"] == 4 and 0.0 <= final["mAP"] <= 1.0
    if style != "token":
        with pytest.raises(InputError, match="mappings=DIR"):
            getattr(methods, builder)(AgentContext(style, tiny_open_clip, options={}))
