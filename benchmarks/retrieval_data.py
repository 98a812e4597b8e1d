"""Cost of the retrieval family's data side: rendering, metrics, env steps. Prints a table.

- rendering: scenes of the synthetic dataset (the default contexts, one concept each) at a
  given image size, split into scene building (placement + MJCF), rendering (compile, upload,
  draw, read back; several views per scene) and PNG encoding;
- metrics: ``query_metrics`` on a pool of the default dataset's size (3078 images);
- env: ``reset`` and ``step`` of ``kdpe_gym/PersonalizedRetrieval-v0`` on a dataset root
  (``--root``; skipped without it) with random scores.

    MUJOCO_GL=egl python benchmarks/retrieval_data.py [--scenes 60] [--image-size 224]
        [--root DIR]
"""

from __future__ import annotations

import argparse
import io
import statistics
import time

import numpy as np
from PIL import Image

from kdpe_gym.retrieval.metrics import query_metrics
from kdpe_gym.retrieval.synthetic.concepts import design_concepts
from kdpe_gym.retrieval.synthetic.contexts import evaluation_contexts
from kdpe_gym.retrieval.synthetic.generator import PNG_COMPRESS_LEVEL


def _rendering(scenes: int, image_size: int, views: int) -> list[tuple[str, str]]:
    from kdpe_gym.retrieval.synthetic.renderer import SceneRenderer
    from kdpe_gym.retrieval.synthetic.scene import build_scene, sample_views

    concepts = design_concepts(np.random.default_rng(0), 20, 6, set())
    contexts = [c for c in evaluation_contexts() if c.arity == 1]
    build, render, encode = [], [], []
    with SceneRenderer(image_size) as renderer:
        for index in range(scenes):
            start = time.perf_counter()
            scene = build_scene([concepts[index % 20]], contexts[index % len(contexts)], image_size)
            built = time.perf_counter()
            images = renderer.render(
                scene, sample_views(scene, views, np.random.default_rng(index))
            )
            rendered = time.perf_counter()
            for image in images:
                Image.fromarray(image).save(
                    io.BytesIO(), format="PNG", compress_level=PNG_COMPRESS_LEVEL
                )
            encoded = time.perf_counter()
            build.append(built - start)
            render.append(rendered - built)
            encode.append(encoded - rendered)
    per_image = (sum(build) + sum(render) + sum(encode)) / (scenes * views)
    return [
        (f"scene build (median, {scenes} scenes)", f"{1000 * statistics.median(build):.1f} ms"),
        (
            f"scene render, {views} views of {image_size}² (median)",
            f"{1000 * statistics.median(render):.1f} ms",
        ),
        (f"PNG encoding of {views} images (median)", f"{1000 * statistics.median(encode):.1f} ms"),
        ("images per second (all three)", f"{1 / per_image:.1f}"),
    ]


def _metrics(pool: int, repeats: int) -> list[tuple[str, str]]:
    rng = np.random.default_rng(0)
    times = []
    for _ in range(repeats):
        scores = rng.random(pool)
        truth = rng.choice(pool, 3, replace=False)
        start = time.perf_counter()
        query_metrics(scores, truth)
        times.append(time.perf_counter() - start)
    return [
        (
            f"query_metrics, pool {pool} (median of {repeats})",
            f"{1e6 * statistics.median(times):.0f} µs",
        )
    ]


def _env(root: str, steps: int) -> list[tuple[str, str]]:
    import gymnasium as gym

    import kdpe_gym  # noqa: F401

    env = gym.make("kdpe_gym/PersonalizedRetrieval-v0", root=root)
    start = time.perf_counter()
    env.reset(seed=0)
    reset = time.perf_counter() - start
    rng = np.random.default_rng(0)
    size = env.action_space.shape[0]
    times = []
    for _ in range(steps):
        action = rng.random(size).astype(np.float32)
        start = time.perf_counter()
        _, _, _, truncated, _ = env.step(action)
        times.append(time.perf_counter() - start)
        if truncated:
            break
    return [
        ("env reset (load k=5 support images per concept)", f"{1000 * reset:.0f} ms"),
        (
            f"env step, pool {size} (median of {len(times)})",
            f"{1000 * statistics.median(times):.2f} ms",
        ),
    ]


def main() -> None:
    """Parse the options, time each part, print one Markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=60)
    parser.add_argument("--views", type=int, default=3)
    parser.add_argument("--image-size", type=int, default=224)
    parser.add_argument("--root", help="a dataset root for the env rows (skipped without it)")
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    rows = _rendering(args.scenes, args.image_size, args.views)
    rows += _metrics(3078, 200)
    if args.root:
        rows += _env(args.root, args.steps)
    print("| what | time |\n|---|---:|")
    for name, value in rows:
        print(f"| {name} | {value} |")


if __name__ == "__main__":
    main()
