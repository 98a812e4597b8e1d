"""The shape every agent has, in every env family, and what the benchmark gives it to build one.

An agent is anything that answers an observation with an action: a diffusion policy with a
selector (manipulation), a grasp planner over a completed cloud (grasping), a personalization
method over an embedder (retrieval). The benchmark builds agents from a method registry entry
and an :class:`AgentContext`, resets them with each episode's seed and the env's reset ``info``,
and calls :meth:`Agent.act` until the episode ends.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Agent(Protocol):
    """An env-facing decision maker.

    ``reset(seed=..., info=...)`` starts an episode: ``seed`` is the episode's env seed (agents
    derive their own randomness from it, never from a global RNG); ``info`` is the ``info``
    returned by ``env.reset`` (e.g. the retrieval env's image pool), or ``None``.
    ``act(observation)`` returns the action for ``env.step``. Agents may also define
    ``episode_stats() -> dict`` (JSON-safe numbers merged into the episode's benchmark record)
    and the SB3-compatible ``predict(observation, state=None, episode_start=None,
    deterministic=True)``.
    """

    def reset(self, seed: int | None = None, info: Mapping[str, Any] | None = None) -> None:
        """Start an episode."""
        ...

    def act(self, observation: Any) -> Any:
        """The action for ``observation``."""
        ...


@dataclass(frozen=True)
class AgentContext:
    """What the benchmark knows when it builds the agent of one method for one report column.

    Attributes:
        method: the method registry name (``"kdpe"``, ``"oracle"``, ``"token"``, …).
        artifact: the trained thing the column evaluates (a policy checkpoint, a completion
            model, an embedder), or ``None`` for methods that need none.
        options: the run's settings (population, sampler, device, threads, shots, …), as
            plain values; builders read what they need and ignore the rest.
        selector_seed: seed of the method's own randomness for this repeat (differs between
            repeats of stochastic methods, equal across episodes).
        env: the in-process env, only for privileged methods (oracles read ground truth from
            ``env.unwrapped``); ``None`` otherwise.
    """

    method: str
    artifact: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    selector_seed: int = 0
    env: Any = None


class SB3Predict:
    """Stable-Baselines3's ``predict`` for a stateless agent, from its ``act``: mixed into the
    grasp, completion and retrieval agents so ``evaluate_policy`` can drive them."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        """``(action, state)``; the agents are deterministic given their seed and keep no
        recurrent state, so ``state`` passes through and ``deterministic`` is not needed."""
        del episode_start, deterministic
        return self.act(observation), state  # type: ignore[attr-defined]
