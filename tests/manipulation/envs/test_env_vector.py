"""The environments inside Gymnasium's vector envs (each worker owns its simulator/renderer)."""

import os
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)


def _step_vector(vec: gym.vector.VectorEnv, steps: int) -> dict[str, np.ndarray]:
    obs, info = vec.reset(seed=[1, 2])
    assert info["is_success"].shape == (2,)
    assert not np.array_equal(obs["object"][0], obs["object"][1])  # different seeds, scenes
    for _ in range(steps):
        obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 7), dtype=np.float32))
        assert reward.shape == terminated.shape == truncated.shape == (2,)
    return obs


def test_sync_vector_env_steps() -> None:
    make = partial(gym.make, "kdpe_gym/Lift-v0", action_mode="delta")
    vec = gym.vector.SyncVectorEnv([make, make])
    try:
        obs = _step_vector(vec, steps=3)
        assert obs["robot0_eef_pos"].shape == (2, 3)
    finally:
        vec.close()


@pytest.mark.slow
def test_async_vector_env_with_images_steps() -> None:
    # "module:id" makes a spawned worker import kdpe_gym (and so register the ids) itself.
    make = partial(
        gym.make, "kdpe_gym:kdpe_gym/Lift-v0", action_mode="delta", obs_mode="both", image_size=32
    )
    vec = gym.vector.AsyncVectorEnv([make, make], context="spawn")
    try:
        obs = _step_vector(vec, steps=3)
        assert obs["agentview_image"].shape == (2, 32, 32, 3)
        assert obs["agentview_image"].dtype == np.uint8
        assert obs["agentview_image"].std() > 1.0
    finally:
        vec.close()


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # fork() of a threaded process
def test_image_env_in_a_forked_child_of_an_egl_process_raises_instead_of_hanging() -> None:
    parent = gym.make("kdpe_gym/Lift-v0", obs_mode="image", image_size=16)
    parent.reset(seed=0)  # this process now holds an initialised EGL display
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: report what constructing an image env does, then leave at once
        os.close(read_end)
        try:
            gym.make("kdpe_gym/Lift-v0", obs_mode="image", image_size=16)
            message = b"constructed"
        except RuntimeError as exc:
            message = str(exc).encode()
        os.write(write_end, message[:4000])
        os._exit(0)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        message = pipe.read().decode()
    os.waitpid(pid, 0)
    parent.close()
    assert "EGL does not survive fork" in message and "spawn" in message
