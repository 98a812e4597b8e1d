"""DP / KDPE / Tr-KDPE / KDPE-OOD in a gym.make loop, vector envs and SB3's evaluate_policy."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from kdpe_gym.manipulation.wrappers.observations import LayoutMismatchError
from kdpe_gym.manipulation.wrappers.policies import (
    POLICIES,
    DPPolicy,
    KDPEOODPolicy,
    KDPEPolicy,
    SelectionPolicy,
    TrKDPEPolicy,
)
from kdpe_gym.selection import Bandwidths
from tests.manipulation.wrappers.toy_env import TOY_HORIZON, TOY_ID, ToyReachEnv

N = 6
CLASSES = [DPPolicy, KDPEPolicy, TrKDPEPolicy, KDPEOODPolicy]


@pytest.fixture(scope="module")
def policies(tiny_checkpoint) -> dict[str, SelectionPolicy]:
    return {
        cls.method: cls.from_pretrained(tiny_checkpoint, population_size=N, num_inference_steps=4)
        for cls in CLASSES
    }


def run_episode(policy: SelectionPolicy, env: gym.Env, seed: int) -> tuple[int, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    actions = []
    for _ in range(TOY_HORIZON):
        action = policy.act(obs)
        assert action.shape == (10,) and action.dtype == np.float32
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return len(actions), np.stack(actions)


@pytest.mark.parametrize("method", ["dp", "kdpe", "tr-kdpe", "kdpe-ood"])
def test_each_wrapper_runs_episodes_in_a_gym_make_loop(policies, method):
    policy = policies[method]
    env = gym.make(TOY_ID)
    policy.check_env(env)
    for seed in (0, 1):
        steps, _ = run_episode(policy, env, seed)
        assert steps >= 1
        # A new population every n_action_steps (8): decisions at steps 0, 8, 16, ...
        assert [r.env_step for r in policy.records] == list(range(0, steps, 8))
        record = policy.records[0]
        assert record.method == method and record.episode_seed == seed
        assert record.scores.shape == (N,) and record.last_actions.shape == (N, 10)
        assert record.chosen.shape == (8, 10)
        assert 0 <= record.index < N
        summary = record.summary()
        assert summary["population"] == N and summary["method"] == method


def test_kernel_methods_pick_their_extreme_and_dp_draws_from_the_same_population(policies):
    env = gym.make(TOY_ID)
    records = {}
    for method, policy in policies.items():
        run_episode(policy, env, seed=5)
        records[method] = policy.records[0]
    base = records["dp"].last_actions
    for record in records.values():
        np.testing.assert_array_equal(record.last_actions, base)  # same noise, same population
    assert records["kdpe"].index == int(np.argmax(records["kdpe"].scores))
    assert records["kdpe-ood"].index == int(np.argmin(records["kdpe-ood"].scores))
    assert records["tr-kdpe"].index == int(np.argmax(records["tr-kdpe"].scores))
    np.testing.assert_allclose(records["kdpe"].scores, records["kdpe-ood"].scores)


@pytest.mark.parametrize("method", ["dp", "kdpe"])
def test_same_seed_same_choices_and_actions(policies, method):
    env = gym.make(TOY_ID)
    _, first = run_episode(policies[method], env, seed=3)
    picks = [r.index for r in policies[method].records]
    _, again = run_episode(policies[method], env, seed=3)
    assert picks == [r.index for r in policies[method].records]
    np.testing.assert_array_equal(first, again)


def test_batched_vector_env_matches_single_env_rollouts(policies):
    policy = policies["kdpe"]
    vec = gym.make_vec(TOY_ID, num_envs=2, vectorization_mode="sync")
    obs, _ = vec.reset(seed=[7, 8])
    policy.reset(seed=[7, 8])
    batched = []
    for _ in range(10):
        action = policy.act(obs)
        assert action.shape == (2, 10)
        batched.append(action)
        obs, *_ = vec.step(action)
    env = gym.make(TOY_ID)
    _, single = run_episode(policy, env, seed=8)
    np.testing.assert_allclose(np.stack(batched)[:, 1], single[:10], atol=1e-4)


@pytest.mark.parametrize("method", ["dp", "kdpe", "tr-kdpe", "kdpe-ood"])
def test_each_wrapper_runs_in_sb3_evaluate_policy(policies, method):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    policy = policies[method]
    env = Monitor(gym.make(TOY_ID))
    policy.reset()
    mean_reward, std_reward = evaluate_policy(policy, env, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean_reward) and np.isfinite(std_reward)
    assert {r.episode_seed for r in policy.records} == {0, 1}  # episodes numbered from seed 0


def test_sb3_predict_signature_returns_actions_and_state(policies):
    policy = policies["kdpe"]
    env = gym.make(TOY_ID)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    action, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)
    assert action.shape == (10,) and state is None


def test_action_layout_mismatch_names_both_sides(tiny_checkpoint):
    env = ToyReachEnv(action_dim=7)
    with pytest.raises(LayoutMismatchError, match=r"10-D actions.*7-D"):
        KDPEPolicy.from_pretrained(tiny_checkpoint, population_size=N, env=env)


def test_observation_mismatch_names_both_sides(tiny_checkpoint, policies):
    env = ToyReachEnv(with_object=False)
    with pytest.raises(LayoutMismatchError, match=r"observation.environment_state.*provides"):
        policies["kdpe"].check_env(env)
    obs, _ = env.reset(seed=0)
    policies["kdpe"].reset(seed=0)
    with pytest.raises(LayoutMismatchError, match="'object'"):
        policies["kdpe"].act(obs)


def test_constructor_arguments_are_checked(tiny_checkpoint):
    with pytest.raises(ValueError, match="population_size >= 2"):
        KDPEPolicy.from_pretrained(tiny_checkpoint, population_size=1)
    with pytest.raises(ValueError, match="method="):
        SelectionPolicy.from_pretrained(tiny_checkpoint, population_size=4)
    policy = SelectionPolicy.from_pretrained(
        tiny_checkpoint, population_size=4, method="kdpe", bandwidths=Bandwidths(0.1, 0.5, 2.0)
    )
    assert policy.selector.bandwidths == Bandwidths(0.1, 0.5, 2.0)
    assert set(POLICIES) == {"dp", "kdpe", "tr-kdpe", "kdpe-ood"}


@pytest.mark.slow
def test_wrappers_drive_the_robosuite_lift_env(tiny_checkpoint):
    import kdpe_gym  # noqa: F401  (registers kdpe_gym/* ids)

    env = gym.make("kdpe_gym/Lift-v0", max_episode_steps=10)
    policy = KDPEPolicy.from_pretrained(
        tiny_checkpoint, population_size=4, num_inference_steps=2, env=env
    )
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    for _ in range(10):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        assert "is_success" in info
        if terminated or truncated:
            break
    assert truncated or terminated
    assert len(policy.records) == 2


def test_history_is_not_corrupted_when_the_caller_reuses_observation_buffers(policies):
    """The policy keeps past frames; a loop that writes each step into the same arrays (as
    vector envs and the benchmark runner do) must give the rollout of fresh arrays."""
    policy = policies["kdpe"]
    env = gym.make(TOY_ID)
    _, fresh = run_episode(policy, env, seed=5)
    obs, _ = env.reset(seed=5)
    buffers = {k: np.array(v) for k, v in obs.items()}
    policy.reset(seed=5)
    actions = []
    for _ in range(TOY_HORIZON):
        action = policy.act(buffers)
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        for key, value in obs.items():
            buffers[key][...] = value  # in place
        if terminated or truncated:
            break
    np.testing.assert_array_equal(np.stack(actions), fresh)
