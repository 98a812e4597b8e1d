"""The work of a benchmark run as a list of episodes, each with its seeds fixed in advance."""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass

import numpy as np

from kdpe_gym.benchmark.config import BenchConfig, CheckpointSpec, EnvKwargs, freeze_kwargs


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode: which column (checkpoint or setting), which method, scene and noise.

    ``env_seed`` is the scene (the same for every method); the diffusion noise of decision k is
    derived from (``env_seed``, k) by the policy, so it is shared by every method too;
    ``selector_seed`` drives stochastic selectors and differs between repeats. It depends on
    the method and the repeat alone, and agents mix it with ``env_seed`` for each episode's
    draws, so an episode's randomness follows from (``env_seed``, method, repeat): the scene
    plays the same whether it is episode 3 of a run from seed 100000 or episode 0 of a run
    from seed 100003.
    """

    task: str
    env_id: str
    quality: str
    checkpoint: str
    method: str
    repeat: int
    episode: int
    env_seed: int
    selector_seed: int
    env_kwargs: EnvKwargs = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "env_kwargs", freeze_kwargs(self.env_kwargs))

    @property
    def key(self) -> tuple[str, str, str, str, int, int]:
        """Identifies the episode in the results store (resume skips finished keys)."""
        return (self.env_id, self.quality, self.checkpoint, self.method, self.repeat, self.episode)

    @property
    def group(self) -> tuple[str, str, str, str, int]:
        """Episodes that share one policy instance and one vector env."""
        return (self.env_id, self.quality, self.checkpoint, self.method, self.repeat)

    def to_dict(self) -> dict:
        """The spec as a plain dict (stored in each record)."""
        return asdict(self)


def selector_seed(method: str, repeat: int) -> int:
    """Seed of a method's own randomness in one repeat, independent of the env and noise streams.

    It depends on the full method name and the repeat only, never on the run's base seed or
    the episode's place in the run: agents combine it with each episode's env seed, so a scene
    replayed alone (``--base-seed S --episodes 1``) gets the draws it got inside a larger run.
    """
    digest = hashlib.sha256(method.encode("utf-8")).digest()
    words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]
    state = np.random.SeedSequence([*words, int(repeat), 2]).generate_state(1)
    return int(state[0])


def plan_episodes(config: BenchConfig) -> list[EpisodeSpec]:
    """Every episode of the run, in a fixed order (column, method, repeat, episode)."""
    specs: list[EpisodeSpec] = []
    checkpoints: tuple[CheckpointSpec, ...] = config.checkpoints
    for ckpt in checkpoints:
        env_id = config.env_id(ckpt.task)
        for method in config.methods:
            for repeat in range(config.repeats_for(method)):
                seed = selector_seed(method, repeat)
                for episode in range(config.episodes):
                    specs.append(
                        EpisodeSpec(
                            task=ckpt.task,
                            env_id=env_id,
                            quality=ckpt.quality,
                            checkpoint=ckpt.path,
                            method=method,
                            repeat=repeat,
                            episode=episode,
                            env_seed=config.base_seed + episode,
                            selector_seed=seed,
                            env_kwargs=ckpt.env_kwargs,
                        )
                    )
    return specs
