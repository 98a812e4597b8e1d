"""A second, tiny env family for the benchmark's tests: guess a hidden number.

Importing this module (``kdpe-gym bench --plugins tests.benchmark.toy_family``) registers the
env id ``KDPEToyGuess-v0`` (family ``toy``), two methods (``toy-hint``, deterministic, and
``toy-noisy``, stochastic) and this module as the family's report. Seeds listed in the env's
``fail_reset_seeds`` raise in ``reset``; those in ``nan_seeds`` return a NaN hint, which the
agents refuse. Nothing here imports a simulator or torch.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from kdpe_gym.benchmark.families import FamilyHooks, FamilySpec, register_family
from kdpe_gym.benchmark.methods import MethodSpec, register_method
from kdpe_gym.contracts.agent import AgentContext

GUESS_ID = "KDPEToyGuess-v0"
FAMILY = "toy"
RECORD_INFO_KEYS = ("abs_error", "guesses")


class GuessEnv(gym.Env):
    """A hidden number in [-1, 1]; each step guesses it; ends within 0.05 or after 4 guesses."""

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, fail_reset_seeds=(), nan_seeds=()) -> None:
        self.observation_space = gym.spaces.Dict(
            {
                "hint": gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
                "prompt": gym.spaces.Text(32),
            }
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.fail_reset_seeds = set(fail_reset_seeds)
        self.nan_seeds = set(nan_seeds)

    def _obs(self) -> dict[str, Any]:
        hint = np.array([self._target + self._noise[self._t], self._t], np.float32)
        if self._nan:
            hint[0] = np.nan
        return {"hint": hint, "prompt": f"guess {self._t}"}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed in self.fail_reset_seeds:
            raise RuntimeError("simulated reset failure")
        rng = np.random.default_rng(seed)
        self._target = float(rng.uniform(-1, 1))
        self._noise = rng.normal(0, 0.1, 5)
        self._t = 0
        self._nan = seed in self.nan_seeds
        return self._obs(), {"is_success": False}

    def step(self, action):
        error = abs(float(np.asarray(action).reshape(-1)[0]) - self._target)
        self._t += 1
        success = error < 0.05
        info = {"is_success": success, "abs_error": error, "guesses": self._t}
        return self._obs(), -error, success, self._t >= 4, info


class HintAgent:
    """Answers with the hint (plus seeded noise for the stochastic method)."""

    def __init__(self, noise: float, seed: int) -> None:
        self.noise = noise
        self.seed = seed

    def reset(self, seed: int | None = None, info=None) -> None:
        self._rng = np.random.default_rng([self.seed, seed or 0])
        self._acts = 0

    def act(self, observation: dict[str, Any]) -> np.ndarray:
        hint = float(observation["hint"][0])
        if not np.isfinite(hint):
            raise ValueError("the observation's hint is NaN")
        self._acts += 1
        return np.array([hint + self._rng.normal(0, self.noise)], np.float32)

    def episode_stats(self) -> dict[str, int]:
        return {"acts": self._acts}


def build_hint(context: AgentContext) -> HintAgent:
    return HintAgent(0.0, context.selector_seed)


def build_noisy(context: AgentContext) -> HintAgent:
    return HintAgent(float(context.options.get("noise", 0.2)), context.selector_seed)


def report_markdown(records: list[dict[str, Any]]) -> str:
    """Mean absolute error and success per method and column."""
    lines = [
        "| method | column | episodes | success | mean abs error |",
        "|---|---|---:|---:|---:|",
    ]
    keys = sorted({(r["method"], f"{r['task']} {r['quality']}") for r in records})
    for method, column in keys:
        rows = [
            r for r in records if (r["method"], f"{r['task']} {r['quality']}") == (method, column)
        ]
        errors = [r["abs_error"] for r in rows if r.get("abs_error") is not None]
        mean = f"{np.mean(errors):.3f}" if errors else "error"
        ok = sum(bool(r["success"]) for r in rows)
        lines.append(f"| {method} | {column} | {len(rows)} | {ok} | {mean} |")
    return "\n".join(lines)


def report_plots(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """A CSV of the records' family metrics (the toy family has no plot)."""
    path = Path(out_dir) / "toy.csv"
    rows = [f"{r['method']},{r['episode']},{r.get('abs_error')}" for r in records]
    path.write_text("method,episode,abs_error\n" + "\n".join(rows) + "\n")
    return [path]


class ToyHooks(FamilyHooks):
    """The toy family's say in a run: its own report columns and a settings line."""

    def column_label(self, record: dict[str, Any]) -> str:
        """``"guess <quality>"``."""
        return f"guess {record['quality']}"

    def settings_lines(self, settings) -> list[str]:
        """What the toy family's numbers mean."""
        return ["- toy: hidden numbers in [-1, 1], four guesses"]


if GUESS_ID not in gym.registry:
    gym.register(GUESS_ID, entry_point=GuessEnv)
register_family(
    FamilySpec(FAMILY, __name__, ("toy-hint",), hooks=f"{__name__}:ToyHooks"), env_ids=(GUESS_ID,)
)
register_method(MethodSpec("toy-hint", "Hint", FAMILY, f"{__name__}:build_hint", artifact="none"))
register_method(
    MethodSpec(
        "toy-noisy",
        "Noisy hint",
        FAMILY,
        f"{__name__}:build_noisy",
        stochastic=True,
        artifact="none",
    )
)
