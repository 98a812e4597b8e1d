"""EpisodeGuard records an env's crash, but lets an interrupt stop the run, even when compiled
code has wrapped it (SIGTERM raised inside a numba function reaches Python as a SystemError)."""

from __future__ import annotations

import pytest

from kdpe_gym.benchmark.episode_guard import EpisodeGuard, raise_interrupt
from tests.manipulation.wrappers.toy_env import ToyReachEnv


class _FailingStep(ToyReachEnv):
    def __init__(self, make_error) -> None:
        super().__init__()
        self.make_error = make_error

    def step(self, action):
        raise self.make_error()


def _wrapped_interrupt() -> SystemError:
    try:
        raise SystemExit(143)
    except SystemExit as exit_:
        try:
            raise SystemError("CPUDispatcher returned a result with an exception set") from exit_
        except SystemError as err:
            return err


def test_a_crash_is_recorded_and_ends_the_episode():
    guard = EpisodeGuard(_FailingStep(lambda: RuntimeError("physics")))
    guard.reset(seed=0)
    *_, info = guard.step(guard.action_space.sample())
    assert info["episode_end"] and "RuntimeError: physics" in info["error"]


@pytest.mark.parametrize(
    ("make_error", "stop"),
    [(_wrapped_interrupt, SystemExit), (lambda: KeyboardInterrupt(), KeyboardInterrupt)],
)
def test_an_interrupt_is_raised_not_recorded(make_error, stop):
    guard = EpisodeGuard(_FailingStep(make_error))
    guard.reset(seed=0)
    with pytest.raises(stop):
        guard.step(guard.action_space.sample())


def test_raise_interrupt_follows_the_cause_chain_only_to_interrupts():
    raise_interrupt(ValueError("plain"))  # nothing behind it: returns
    with pytest.raises(SystemExit) as caught:
        raise_interrupt(_wrapped_interrupt())
    assert caught.value.code == 143
