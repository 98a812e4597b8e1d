"""The MimicGen ids through gym.make: registration, checkers, seeding, colour shift."""

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from tests.manipulation.envs.env_checks import assert_checkers_pass, slow_unless

IDS = [
    f"kdpe_gym/{name}{suffix}"
    for name in ("Coffee", "StackThree", "ThreePieceAssembly")
    for suffix in ("-v0", "-ColorShift-v0")
]
FAST_IDS = {"kdpe_gym/StackThree-v0"}


@pytest.mark.parametrize("env_id", IDS)
def test_ids_are_registered_with_horizon_700(env_id: str) -> None:
    spec = gym.spec(env_id)
    assert spec.max_episode_steps == 700
    assert spec.kwargs["color_shift"] == ("ColorShift" in env_id)


@pytest.mark.parametrize("env_id", slow_unless(IDS, FAST_IDS))
def test_gymnasium_and_sb3_checkers_pass(env_id: str) -> None:
    assert_checkers_pass(env_id)


@pytest.mark.parametrize(
    "env_id",
    [
        "kdpe_gym/Coffee-ColorShift-v0",
        *slow_unless(
            ["kdpe_gym/StackThree-ColorShift-v0", "kdpe_gym/ThreePieceAssembly-v0"], FAST_IDS
        ),
    ],
)
def test_same_seed_same_scene_and_steps(env_id: str) -> None:
    env = gym.make(env_id)
    try:
        first, info = env.reset(seed=11)
        assert info["is_success"] is False
        hold = env.unwrapped.hold_action()
        after_first = env.step(hold)[0]
        again, _ = env.reset(seed=11)
        after_again = env.step(hold)[0]
        other, _ = env.reset(seed=12)
        for key in first:
            np.testing.assert_array_equal(first[key], again[key])
            np.testing.assert_array_equal(after_first[key], after_again[key])
        assert not np.allclose(first["object"], other["object"])
    finally:
        env.close()
