"""Embedders: tokenizer, compact dual encoder, trainer and checkpoints, open_clip adapter."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from kdpe_gym.errors import InputError, MissingInputError
from kdpe_gym.retrieval.embedders import checkpoints
from kdpe_gym.retrieval.embedders.loading import load_embedder
from kdpe_gym.retrieval.embedders.model import DualEncoderConfig
from kdpe_gym.retrieval.embedders.open_clip_adapter import parse_open_clip_spec
from kdpe_gym.retrieval.embedders.presets import PRESETS, get_preset
from kdpe_gym.retrieval.embedders.protocol import Embedder
from kdpe_gym.retrieval.embedders.tokenizer import PromptTokenizer
from kdpe_gym.retrieval.embedders.training import CaptionedImages, train_embedder

COLOURS = {"red": (220, 30, 30), "green": (30, 200, 40), "blue": (30, 40, 220)}


def coloured_pairs(count: int = 24, seed: int = 0) -> CaptionedImages:
    """Squares of three colours on noisy backgrounds, captioned by their colour."""
    rng = np.random.default_rng(seed)
    images, captions = [], []
    names = list(COLOURS)
    for i in range(count):
        name = names[i % len(names)]
        image = rng.integers(0, 60, (20, 20, 3), dtype=np.uint8)
        top, left = rng.integers(0, 8, 2)
        image[top : top + 12, left : left + 12] = COLOURS[name]
        images.append(image)
        captions.append(f"a {name} square on a dark floor")
    return CaptionedImages(images, captions, source="test-squares")


def state_bytes(path: Path) -> dict[str, bytes]:
    from safetensors.torch import load_file

    weights = load_file(str(path / checkpoints.WEIGHTS_FILE))
    return {k: v.numpy().tobytes() for k, v in weights.items()}


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("embedder") / "tiny"
    train_embedder(coloured_pairs(), get_preset("tiny"), out, progress=False)
    return out


def test_placeholder_is_one_token_even_next_to_punctuation():
    tokenizer = PromptTokenizer(context_length=16)
    ids = tokenizer.tokenize(["*'s hat", "* in front of *,", "a cat"])
    assert tokenizer.placeholder_count(ids).tolist() == [1, 2, 0]
    assert ids.shape == (3, 16)
    assert int(ids[0, 0]) == tokenizer.start_id
    assert (ids.argmax(dim=1) == (ids == tokenizer.end_id).int().argmax(dim=1)).all()
    with pytest.raises(TypeError):
        tokenizer.tokenize("a single string")


def test_training_writes_a_documented_checkpoint_and_keeps_the_global_rng(tiny_checkpoint):
    before = torch.random.get_rng_state()
    out = tiny_checkpoint.parent / "again"
    train_embedder(coloured_pairs(), get_preset("tiny"), out, progress=False)
    assert torch.equal(before, torch.random.get_rng_state())
    description = json.loads((out / checkpoints.DESCRIPTION_FILE).read_text())
    assert description["format"] == checkpoints.FORMAT and description["complete"]
    assert description["training"]["steps_done"] == get_preset("tiny").steps
    assert description["training"]["pairs"] == 24
    assert description["training"]["distinct_captions"] == 3
    assert np.isfinite(description["training"]["loss"])
    assert not (out / checkpoints.STATE_FILE).exists()
    tokenizer = PromptTokenizer(24)
    red = set(tokenizer.tokenize(["red"])[0, 1:2].tolist())
    assert red <= set(description["vocabulary_ids"])
    # Same seed, same data: the same weights bit for bit.
    assert state_bytes(out) == state_bytes(tiny_checkpoint)


def test_resumed_training_equals_the_uninterrupted_run(tiny_checkpoint, tmp_path, monkeypatch):
    out = tmp_path / "interrupted"
    original = checkpoints.save_checkpoint
    calls = []

    def save_then_stop(*args, **kwargs):
        original(*args, **kwargs)
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(checkpoints, "save_checkpoint", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
        train_embedder(coloured_pairs(), get_preset("tiny"), out, progress=False)
    monkeypatch.setattr(checkpoints, "save_checkpoint", original)
    description = checkpoints.read_description(out)
    assert not description["complete"] and description["training"]["steps_done"] == 3
    with pytest.raises(InputError, match="unfinished"):
        load_embedder(out)
    with pytest.raises(InputError, match="--resume"):
        train_embedder(coloured_pairs(), get_preset("tiny"), out, progress=False)
    with pytest.raises(InputError, match="other data"):
        train_embedder(coloured_pairs(seed=1), get_preset("tiny"), out, resume=True, progress=False)
    train_embedder(coloured_pairs(), get_preset("tiny"), out, resume=True, progress=False)
    assert state_bytes(out) == state_bytes(tiny_checkpoint)


def test_compact_embedder_outputs_are_normalised_and_token_path_matches(tiny_checkpoint):
    embedder = load_embedder(tiny_checkpoint)
    assert isinstance(embedder, Embedder)
    images = coloured_pairs(5).images
    image_embeddings = embedder.encode_images(list(images))
    texts = ["a red square", "* on a dark floor", "a blue square"]
    text_embeddings = embedder.encode_texts(texts)
    assert image_embeddings.shape == (5, embedder.embed_dim)
    assert text_embeddings.shape == (3, embedder.embed_dim)
    assert torch.allclose(image_embeddings.norm(dim=1), torch.ones(5), atol=1e-5)
    assert torch.allclose(text_embeddings.norm(dim=1), torch.ones(3), atol=1e-5)
    # Batching (and cutting the padding after the batch's longest text) changes no embedding.
    alone = embedder.encode_images(list(images[:1]))[0]
    assert torch.allclose(alone, image_embeddings[0], atol=1e-6)
    assert torch.allclose(embedder.encode_texts(texts[:1])[0], text_embeddings[0], atol=1e-6)
    ids = embedder.tokenizer.tokenize(texts)
    table = embedder.token_embedding_table()
    assert table.shape == (embedder.tokenizer.vocab_size, embedder.token_width)
    rows = table[ids].clone().requires_grad_(True)
    from_embeddings = embedder.encode_token_embeddings(ids, rows)
    assert torch.allclose(from_embeddings.detach(), text_embeddings, atol=1e-5)
    from_embeddings.sum().backward()
    star = ids == embedder.tokenizer.placeholder_id
    assert rows.grad[star].abs().sum() > 0
    with pytest.raises(ValueError, match="image 0"):
        embedder.encode_images([np.zeros((4, 4), dtype=np.uint8)])


def test_a_short_training_run_aligns_colours_with_their_words(tmp_path):
    preset = get_preset("tiny").with_overrides(steps=60, batch_size=12, lr=3e-3)
    pairs = coloured_pairs(48)
    embedder = load_embedder(train_embedder(pairs, preset, tmp_path / "e", progress=False))
    texts = embedder.encode_texts([f"a {name} square on a dark floor" for name in COLOURS])
    scores = embedder.encode_images(list(pairs.images)) @ texts.T
    predicted = scores.argmax(dim=1).numpy()
    truth = np.arange(len(pairs.images)) % len(COLOURS)
    assert (predicted == truth).mean() > 0.8


def test_bad_inputs_raise_input_errors(tmp_path):
    with pytest.raises(MissingInputError):
        load_embedder(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="not a kdpe-gym embedder"):
        load_embedder(tmp_path / "empty")
    with pytest.raises(InputError, match="no embedder"):
        load_embedder("")
    with pytest.raises(InputError, match="unknown embedder preset"):
        get_preset("huge")
    with pytest.raises(InputError, match="captions"):
        CaptionedImages([np.zeros((4, 4, 3), np.uint8)] * 2, ["a"])
    with pytest.raises(InputError, match="open_clip:MODEL:PATH"):
        parse_open_clip_spec("open_clip:ViT-B-32")
    assert parse_open_clip_spec("open_clip:ViT-B-32:/w/a:b.pt") == ("ViT-B-32", Path("/w/a:b.pt"))
    assert set(PRESETS) >= {"cpu-small", "tiny"}


def test_config_round_trips_and_rejects_bad_shapes():
    config = PRESETS["cpu-small"].model
    assert DualEncoderConfig.from_json(json.loads(json.dumps(config.to_json()))) == config
    with pytest.raises(ValueError, match="divisible"):
        DualEncoderConfig(text_width=30, text_heads=4)
    with pytest.raises(ValueError, match="unknown"):
        DualEncoderConfig.from_json({"width": 3})


@pytest.fixture(scope="module")
def tiny_open_clip(tmp_path_factory) -> str:
    """A randomly initialised tiny open_clip CLIP saved as config JSON plus weights file."""
    import open_clip

    folder = tmp_path_factory.mktemp("open_clip")
    config = {
        "embed_dim": 16,
        "vision_cfg": {
            "image_size": 32,
            "layers": 1,
            "width": 32,
            "patch_size": 8,
            "head_width": 16,
        },
        "text_cfg": {
            "context_length": 20,
            "vocab_size": 49408,
            "width": 32,
            "heads": 2,
            "layers": 1,
        },
    }
    (folder / "KdpeTinyCLIP.json").write_text(json.dumps(config))
    open_clip.add_model_config(folder / "KdpeTinyCLIP.json")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        model = open_clip.create_model("KdpeTinyCLIP", pretrained=None)
    torch.save(model.state_dict(), folder / "weights.pt")
    return f"open_clip:KdpeTinyCLIP:{folder / 'weights.pt'}"


def test_open_clip_adapter_loads_local_weights_and_edits_tokens(tiny_open_clip):
    before = torch.random.get_rng_state()
    embedder = load_embedder(tiny_open_clip)
    assert torch.equal(before, torch.random.get_rng_state())
    assert isinstance(embedder, Embedder) and embedder.embed_dim == 16
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 256, (40, 50, 3), dtype=np.uint8) for _ in range(3)]
    image_embeddings = embedder.encode_images(images)
    assert image_embeddings.shape == (3, 16)
    assert torch.allclose(image_embeddings.norm(dim=1), torch.ones(3), atol=1e-5)
    texts = ["a photo of *", "* wearing sunglasses"]
    text_embeddings = embedder.encode_texts(texts)
    ids = embedder.tokenizer.tokenize(texts)
    direct = torch.nn.functional.normalize(embedder.model.encode_text(ids), dim=-1)
    assert torch.allclose(text_embeddings, direct, atol=1e-5)
    table = embedder.token_embedding_table()
    assert torch.allclose(embedder.encode_token_embeddings(ids, table[ids]), direct, atol=1e-5)
    assert len(embedder.vocabulary_ids()) == table.shape[0]
    # The loaded weights are the saved ones, not a fresh random model.
    again = load_embedder(tiny_open_clip)
    assert torch.equal(again.encode_texts(texts), text_embeddings)


def test_open_clip_adapter_never_downloads(tmp_path):
    with pytest.raises(MissingInputError, match="nothing is downloaded"):
        load_embedder(f"open_clip:ViT-B-32:{tmp_path / 'missing.pt'}")
    weights = tmp_path / "w.pt"
    weights.write_bytes(b"")
    with pytest.raises(InputError, match="no architecture"):
        load_embedder(f"open_clip:NoSuchModel:{weights}")


def test_train_embedder_command(tmp_path, monkeypatch, capsys):
    import argparse

    from kdpe_gym.cli import COMMAND_MODULES
    from kdpe_gym.retrieval.embedders import commands
    from kdpe_gym.retrieval.embedders import pairs as pairs_module

    assert commands.__name__ in COMMAND_MODULES
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command"))
    data = tmp_path / "data"
    data.mkdir()
    seen = {}

    def fake_pairs(root, image_size, progress=True):
        seen["args"] = (root, image_size)
        return coloured_pairs()

    monkeypatch.setattr(pairs_module, "load_caption_pairs", fake_pairs)
    out = tmp_path / "ckpt"
    argv = ["train-embedder", "--data", str(data), "--out", str(out), "--preset", "tiny", "--quiet"]
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    assert seen["args"] == (data, get_preset("tiny").model.image_size)
    assert "embedder complete" in capsys.readouterr().out
    with pytest.raises(InputError, match="--resume"):
        args.func(args)
    resumed = parser.parse_args([*argv, "--resume"])
    assert resumed.func(resumed) == 0
    assert load_embedder(out).embed_dim == get_preset("tiny").model.embed_dim


def test_augmentations_are_seeded_keep_hues_and_flip_only_where_allowed():
    from kdpe_gym.retrieval.embedders.training import augment, step_generator

    preset = get_preset("cpu-base").with_overrides(jitter=0)
    images = torch.zeros((6, 3, 16, 16))
    images[:, 0, :, :8] = 0.9  # red left half
    allowed = torch.tensor([True, True, True, False, False, False])
    first = augment(images, preset, allowed, step_generator(0, 5))
    again = augment(images, preset, allowed, step_generator(0, 5))
    assert torch.equal(first, again)
    assert not torch.equal(first, augment(images, preset, allowed, step_generator(0, 6)))
    assert torch.all(first[:, 1:] == 0)  # no green or blue appears: the colour stays red
    left = first[:, 0, :, :4].mean(dim=(1, 2))
    right = first[:, 0, :, -4:].mean(dim=(1, 2))
    assert torch.all(left[3:] > right[3:])  # never flipped where the caption forbids it
    flips = [
        bool(augment(images, preset, allowed, step_generator(0, s))[:3, 0, :, -4:].mean() > 0.3)
        for s in range(20)
    ]
    assert any(flips)


def test_pairs_of_one_group_are_positives():
    from torch.nn import functional as F

    from kdpe_gym.retrieval.embedders.training import contrastive_loss

    generator = torch.Generator().manual_seed(0)
    images = F.normalize(torch.randn(4, 8, generator=generator), dim=-1)
    texts = F.normalize(torch.randn(4, 8, generator=generator), dim=-1)
    captions = torch.tensor([0, 1, 2, 2])
    groups = torch.tensor([5, 5, 6, 7])
    scale = torch.tensor(np.log(10.0))
    positives = torch.tensor(
        [[1, 1, 0, 0], [1, 1, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]], dtype=torch.float32
    )
    targets = positives / positives.sum(dim=1, keepdim=True)
    logits = 10.0 * images @ texts.T
    expected = 0.5 * (F.cross_entropy(logits, targets) + F.cross_entropy(logits.T, targets))
    got = contrastive_loss(images, texts, captions, scale, groups)
    assert torch.allclose(got, expected)
    assert not torch.allclose(contrastive_loss(images, texts, captions, scale), expected)


def test_validation_scores_the_model_during_training_and_keeps_the_best(tmp_path):
    from kdpe_gym.retrieval.embedders.training import BEST_DIR

    calls = []

    def validate(model):
        assert not model.training
        calls.append(1)
        return {"mAP_text": 0.1 * len(calls), "score": [0.2, 0.5][len(calls) - 1]}

    out = tmp_path / "validated"
    preset = get_preset("tiny")
    train_embedder(
        coloured_pairs(), preset, out, progress=False, validate=validate, validate_every=3
    )
    training = checkpoints.read_description(out)["training"]
    assert [p["step"] for p in training["validation"]] == [3, 6]
    assert training["best_step"] == 6
    best = checkpoints.read_description(out / BEST_DIR)
    assert best["complete"] and best["training"]["steps_done"] == 6
    assert load_embedder(out / BEST_DIR).embed_dim == preset.model.embed_dim
