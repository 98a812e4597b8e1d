"""Per-decision latency of population sampling and selection (prints a Markdown table).

Measures, for one observation and DDIM with 10 steps: one trajectory; a population of N = 10
and N = 100 in one batched denoising run; N = 100 sequential single samples; and each
selector on the population of 100 (its executed slice of 8 actions). Runs on the CPU and, when
present, on the GPU. The model is a checkpoint (``--checkpoint``) or, by default, a freshly
initialised LeRobot DiffusionPolicy of the ``cpu-small`` size on Lift's low-dim observation
(latency does not depend on the weights).

    .venv/bin/python benchmarks/policy.py [--checkpoint CKPT] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch

from kdpe_gym.manipulation.training.presets import get_preset
from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler, decision_generator
from kdpe_gym.selection import make_selector

STATE_DIM, ENV_STATE_DIM, ACTION_DIM = 9, 10, 10


def fresh_checkpoint(folder: Path) -> Path:
    """Save an untrained cpu-small DiffusionPolicy with plausible Lift statistics."""
    from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
    from lerobot.policies.factory import make_pre_post_processors

    preset = get_preset("cpu-small")
    config = DiffusionConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
            "observation.environment_state": PolicyFeature(FeatureType.ENV, (ENV_STATE_DIM,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))},
        horizon=preset.horizon,
        n_obs_steps=preset.n_obs_steps,
        n_action_steps=preset.n_action_steps,
        down_dims=preset.down_dims,
        normalization_mapping={
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.MIN_MAX,
        },
        pretrained_backbone_weights=None,
        device="cpu",
        push_to_hub=False,
    )
    stats = {
        key: {"min": -torch.ones(d), "max": torch.ones(d)}
        for key, d in (
            ("observation.state", STATE_DIM),
            ("observation.environment_state", ENV_STATE_DIM),
            ("action", ACTION_DIM),
        )
    }
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        policy = DiffusionPolicy(config)
    pre, post = make_pre_post_processors(config, dataset_stats=stats)
    for item in (policy, pre, post):
        item.save_pretrained(folder)
    return folder


def timed(fn, repeats: int, sync) -> float:
    """Median wall time of ``fn()`` in milliseconds (one warm-up call first)."""
    fn()
    sync()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        sync()
        times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


def bench_device(checkpoint: Path, device: str, repeats: int) -> dict[str, float]:
    """Latencies (ms) of sampling and selection on ``device``."""
    sampler = DiffusionPopulationSampler.from_pretrained(checkpoint, "DDIM", 10, device=device)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    obs = {
        "observation.state": torch.rand(1, 2, STATE_DIM),
        "observation.environment_state": torch.rand(1, 2, ENV_STATE_DIM),
    }

    def population(n: int):
        return sampler.sample(obs, n, decision_generator(0, 0))

    rows = {
        "1 trajectory": timed(lambda: population(1), repeats, sync),
        "population N=10 (one batch)": timed(lambda: population(10), repeats, sync),
        "population N=100 (one batch)": timed(lambda: population(100), repeats, sync),
        "100 sequential single samples": timed(
            lambda: [population(1) for _ in range(100)], max(1, repeats // 2), sync
        ),
    }
    executed = population(100).executed_actions[0].to(device)
    for method in ("dp", "kdpe", "kdpe-ood", "tr-kdpe"):
        selector = make_selector(method, seed=0)
        rows[f"selection {method} (N=100)"] = timed(
            lambda s=selector: s.select(executed, generator=0), repeats, sync
        )
    return rows


def main() -> None:
    """Print the latency table for the CPU and, if available, the GPU."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, help="LeRobot diffusion checkpoint folder")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    with tempfile.TemporaryDirectory() as tmp:
        checkpoint = args.checkpoint or fresh_checkpoint(Path(tmp))
        results = {d: bench_device(checkpoint, d, args.repeats) for d in devices}
    print(f"torch threads: {torch.get_num_threads()}; DDIM 10 steps; median of {args.repeats}")
    print("| measurement | " + " | ".join(f"{d} (ms)" for d in devices) + " |")
    print("|---|" + "---|" * len(devices))
    for name in results["cpu"]:
        print(f"| {name} | " + " | ".join(f"{results[d][name]:.1f}" for d in devices) + " |")
    for d in devices:
        r = results[d]
        speedup = r["100 sequential single samples"] / r["population N=100 (one batch)"]
        worst = max(v for k, v in r.items() if k.startswith("selection"))
        share = 100 * worst / r["population N=100 (one batch)"]
        print(
            f"\n{d}: batched N=100 is {speedup:.1f}x faster than 100 sequential samples "
            f"(target >= 5x); slowest selection is {share:.2f} % of the population's sampling "
            "time (target <= 2 %)"
        )


if __name__ == "__main__":
    main()
