"""Seeded rollout benchmarks: plan, run (local vector envs or Ray), store, report."""

from kdpe_gym.benchmark.config import BenchConfig, CheckpointSpec, SamplerSpec
from kdpe_gym.benchmark.executors import run_benchmark
from kdpe_gym.benchmark.plan import EpisodeSpec, plan_episodes
from kdpe_gym.benchmark.report import write_report
from kdpe_gym.benchmark.store import ResultStore

__all__ = [
    "BenchConfig",
    "CheckpointSpec",
    "EpisodeSpec",
    "ResultStore",
    "SamplerSpec",
    "plan_episodes",
    "run_benchmark",
    "write_report",
]
