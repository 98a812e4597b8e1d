"""Operator profiles: how a scripted expert behaves, modelled on RoboMimic's human operators.

RoboMimic's ``ph`` data comes from one proficient operator, its ``mh`` data from six operators
of three skill tiers (2 "better", 2 "okay", 2 "worse"). A profile here is the set of operators
a dataset is collected with; an :class:`Operator` is a bundle of behavioural parameters the
waypoint follower and the task scripts read:

- speed: the largest step of the commanded pose per control step (position and rotation);
- hesitation: probability and length of pauses before a waypoint;
- jitter: Gaussian noise on the commanded position, low-pass filtered (a shaky hand);
- re-grasps: probability of a first grasp attempt that misses and is redone;
- detours: probability and size of an extra via-point on the way to a target;
- approach strategies: weights over the alternative ways a task script can solve its task
  (grasp yaw, approach direction, transport height), which makes mh data multimodal.

Every random choice is drawn from a generator seeded by (task, operator, seed), so a demo is
reproducible from those three values.

``operators("mh", pauses=False)`` gives the same six operators without hesitation pauses
(:meth:`Operator.without_pauses`): their speed, jitter, missed grasps, detours and strategies
are unchanged, to test whether pauses in the data drive KDPE's preference for members that
barely move (see :mod:`kdpe_gym.selection.diagnostics`). Skipping the pause draws shifts each
episode's random stream, so such a demo is a different draw from the same operator, not the
paused demo with its pauses cut out.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace

import numpy as np

PROFILES: tuple[str, ...] = ("ph", "mh")

NO_PAUSE_FILTER = "nopause"
"""The episode filter key of demonstrations collected with ``pauses=False``."""


@dataclass(frozen=True)
class Operator:
    """One operator's behaviour (see the module docstring for each parameter's role)."""

    name: str
    tier: str
    max_step: float
    """Largest commanded position change per control step, metres."""
    max_rot_step: float
    """Largest commanded rotation change per control step, radians."""
    pause_prob: float
    pause_steps: tuple[int, int]
    jitter: float
    """Standard deviation of the position noise, metres."""
    jitter_smoothing: float
    """Low-pass coefficient in [0, 1) of the noise (0: white noise)."""
    regrasp_prob: float
    detour_prob: float
    detour_size: float
    strategy_weights: tuple[float, ...]
    """Relative weights over a task's approach strategies (truncated/padded to their number)."""
    position_error: float
    """Standard deviation of the operator's aim error at grasp/place targets, metres."""

    def strategy_probabilities(self, count: int) -> np.ndarray:
        """Probabilities over ``count`` strategies from :attr:`strategy_weights`."""
        weights = np.ones(count)
        given = np.asarray(self.strategy_weights[:count], dtype=np.float64)
        weights[: given.size] = given
        return weights / weights.sum()

    def without_pauses(self) -> Operator:
        """This operator with every other behaviour kept but no hesitation pauses."""
        return replace(self, pause_prob=0.0, pause_steps=(0, 0))

    @property
    def pauses(self) -> bool:
        """Whether the operator ever pauses before a waypoint."""
        return self.pause_prob > 0


PH_OPERATOR = Operator(
    name="ph_1",
    tier="proficient",
    max_step=0.012,
    max_rot_step=0.08,
    pause_prob=0.0,
    pause_steps=(0, 0),
    jitter=0.0,
    jitter_smoothing=0.0,
    regrasp_prob=0.0,
    detour_prob=0.0,
    detour_size=0.0,
    strategy_weights=(1.0, 0.0, 0.0),
    position_error=0.0,
)
"""The proficient operator: fast, smooth, always the same strategy."""


def _mh(name: str, tier: str, **kw: object) -> Operator:
    return Operator(name=name, tier=tier, **kw)  # type: ignore[arg-type]


MH_OPERATORS: tuple[Operator, ...] = (
    _mh(
        "better_1",
        "better",
        max_step=0.012,
        max_rot_step=0.08,
        pause_prob=0.05,
        pause_steps=(2, 6),
        jitter=0.0008,
        jitter_smoothing=0.6,
        regrasp_prob=0.0,
        detour_prob=0.05,
        detour_size=0.04,
        strategy_weights=(0.7, 0.3, 0.0),
        position_error=0.002,
    ),
    _mh(
        "better_2",
        "better",
        max_step=0.011,
        max_rot_step=0.07,
        pause_prob=0.08,
        pause_steps=(2, 8),
        jitter=0.001,
        jitter_smoothing=0.6,
        regrasp_prob=0.03,
        detour_prob=0.08,
        detour_size=0.05,
        strategy_weights=(0.3, 0.7, 0.0),
        position_error=0.002,
    ),
    _mh(
        "okay_1",
        "okay",
        max_step=0.009,
        max_rot_step=0.06,
        pause_prob=0.2,
        pause_steps=(4, 14),
        jitter=0.002,
        jitter_smoothing=0.4,
        regrasp_prob=0.1,
        detour_prob=0.2,
        detour_size=0.06,
        strategy_weights=(0.5, 0.2, 0.3),
        position_error=0.003,
    ),
    _mh(
        "okay_2",
        "okay",
        max_step=0.008,
        max_rot_step=0.06,
        pause_prob=0.25,
        pause_steps=(4, 16),
        jitter=0.0025,
        jitter_smoothing=0.4,
        regrasp_prob=0.12,
        detour_prob=0.25,
        detour_size=0.07,
        strategy_weights=(0.2, 0.4, 0.4),
        position_error=0.003,
    ),
    _mh(
        "worse_1",
        "worse",
        max_step=0.007,
        max_rot_step=0.05,
        pause_prob=0.4,
        pause_steps=(6, 25),
        jitter=0.004,
        jitter_smoothing=0.2,
        regrasp_prob=0.3,
        detour_prob=0.45,
        detour_size=0.09,
        strategy_weights=(0.3, 0.3, 0.4),
        position_error=0.004,
    ),
    _mh(
        "worse_2",
        "worse",
        max_step=0.006,
        max_rot_step=0.045,
        pause_prob=0.45,
        pause_steps=(8, 30),
        jitter=0.005,
        jitter_smoothing=0.2,
        regrasp_prob=0.35,
        detour_prob=0.5,
        detour_size=0.1,
        strategy_weights=(0.4, 0.2, 0.4),
        position_error=0.004,
    ),
)
"""The six mixed-quality operators: 2 better, 2 okay, 2 worse (RoboMimic's mh layout)."""


def operators(profile: str, *, pauses: bool = True) -> tuple[Operator, ...]:
    """The operators of a profile (``"ph"``: one, ``"mh"``: six); ``pauses=False`` removes
    their hesitation pauses and keeps everything else (the ph operator never pauses)."""
    if profile == "ph":
        team = (PH_OPERATOR,)
    elif profile == "mh":
        team = MH_OPERATORS
    else:
        raise ValueError(f"unknown profile {profile!r}; use one of {list(PROFILES)}")
    return team if pauses else tuple(op.without_pauses() for op in team)


def operator_named(name: str) -> Operator:
    """Look an operator up by name (``"ph_1"``, ``"better_1"``, ..., ``"worse_2"``)."""
    for op in (PH_OPERATOR, *MH_OPERATORS):
        if op.name == name:
            return op
    known = [op.name for op in (PH_OPERATOR, *MH_OPERATORS)]
    raise ValueError(f"unknown operator {name!r}; known: {known}")


def operator_rng(task: str, operator: Operator, seed: int) -> np.random.Generator:
    """The generator of every random choice an operator makes in one episode.

    Seeded from (task, operator name, seed) with stable hashes (``crc32``, not ``hash``, which
    Python salts per process).
    """
    key = [zlib.crc32(task.encode()), zlib.crc32(operator.name.encode()), int(seed)]
    return np.random.default_rng(key)
