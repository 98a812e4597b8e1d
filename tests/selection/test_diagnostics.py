"""The displacement diagnostic: a hand-built population, ties, batches, layouts, errors, and its
fields in the policy wrapper's decision records."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
from kdpe_gym.manipulation.wrappers.sampler import Population
from kdpe_gym.selection import (
    ActionLayout,
    KDPESelector,
    displacement_diagnostic,
    member_displacements,
)

# Dyadic numbers, so the tied members' distances are exactly equal in floating point.
EEF = np.array([0.125, -0.25, 0.875])
# Member i's last executed position is EEF + DISTANCES[i] along DIRECTIONS[i]. Sorted by
# distance: member 1 (0), 3 (1/64), 0 (3/64), then 2 and 4 tied at 5/64.
DISTANCES = np.array([3.0, 0.0, 5.0, 1.0, 5.0]) / 64
DIRECTIONS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, -1], [0.6, 0.8, 0], [0, -1, 0]], float)


def hand_built_population(steps: int = 3) -> np.ndarray:
    """(5, steps, 10): earlier actions wander, rotations and grippers differ, and only the last
    action's position fixes each member's displacement."""
    rng = np.random.default_rng(0)
    n = len(DISTANCES)
    pop = np.zeros((n, steps, 10))
    pop[:, :, :3] = EEF + rng.uniform(-0.3, 0.3, (n, steps, 3))
    pop[:, -1, :3] = EEF + DISTANCES[:, None] * DIRECTIONS
    rot = Rotation.random(n * steps, random_state=1).as_matrix()[:, :2, :].reshape(n, steps, 6)
    pop[:, :, 3:9] = rot
    pop[:, :, 9] = rng.uniform(-1, 1, (n, steps))
    return pop


def test_displacements_are_distances_of_the_last_positions():
    np.testing.assert_allclose(
        member_displacements(hand_built_population(), EEF), DISTANCES, atol=1e-12
    )


@pytest.mark.parametrize(
    ("chosen", "rank"),
    [(1, 0.0), (3, 1.0), (0, 2.0), (2, 3.5), (4, 3.5)],
)
def test_rank_of_each_member_with_tied_members_sharing_the_mean_rank(chosen, rank):
    diag = displacement_diagnostic(hand_built_population(), EEF, chosen)
    assert diag.rank == rank
    assert diag.normalized_rank == rank / 4
    assert diag.chosen == pytest.approx(DISTANCES[chosen], abs=1e-12)
    # sorted [0, 1, 3, 5, 5] / 64: median 3/64, 25th percentile 1/64, 75th 5/64
    assert diag.median == pytest.approx(3 / 64, abs=1e-12)
    assert diag.iqr == pytest.approx(4 / 64, abs=1e-12)
    expected_ratio = DISTANCES[chosen] / (3 / 64)
    assert diag.ratio == pytest.approx(expected_ratio, abs=1e-9)


def test_rank_does_not_depend_on_member_order():
    pop = hand_built_population()
    perm = np.array([4, 2, 0, 3, 1])
    for new_index, old_index in enumerate(perm):
        a = displacement_diagnostic(pop, EEF, int(old_index))
        b = displacement_diagnostic(pop[perm], EEF, new_index)
        assert a.rank == b.rank and a.median == b.median and a.iqr == b.iqr


def test_equal_displacements_give_the_middle_rank_and_one_member_gives_nan():
    pop = np.zeros((4, 2, 10))
    pop[:, :, 3:9] = [1, 0, 0, 0, 1, 0]
    pop[:, -1, :3] = EEF + np.eye(3)[[0, 1, 2, 0]] / 32
    for i in range(4):
        diag = displacement_diagnostic(pop, EEF, i)
        assert diag.rank == 1.5 and diag.normalized_rank == 0.5
    single = displacement_diagnostic(pop[:1], EEF, 0)
    assert single.rank == 0.0 and np.isnan(single.normalized_rank)


def test_zero_median_gives_nan_ratio():
    pop = np.zeros((3, 1, 10))
    pop[:, :, 3:9] = [1, 0, 0, 0, 1, 0]
    pop[:, 0, :3] = EEF
    pop[2, 0, :3] += [0.1, 0, 0]
    diag = displacement_diagnostic(pop, EEF, 2)
    assert diag.median == 0.0 and np.isnan(diag.ratio) and diag.rank == 2.0


def test_batches_and_torch_inputs_match_the_single_decisions():
    pop = hand_built_population()
    other = hand_built_population()[::-1].copy()
    batch = np.stack([pop, other])
    eefs = np.stack([EEF, EEF])
    chosen = np.array([2, 0])
    diag = displacement_diagnostic(batch, eefs, chosen)
    assert diag.rank.shape == (2,) and diag.displacements.shape == (2, 5)
    for b in range(2):
        one = displacement_diagnostic(batch[b], EEF, int(chosen[b]))
        assert diag.rank[b] == one.rank and diag.median[b] == one.median
    torch_diag = displacement_diagnostic(
        torch.from_numpy(batch).float(), torch.from_numpy(eefs).float(), torch.tensor(chosen)
    )
    np.testing.assert_array_equal(torch_diag.rank, diag.rank)
    np.testing.assert_allclose(torch_diag.median, diag.median, atol=1e-6)


def test_two_arms_combine_their_position_differences():
    layout = ActionLayout.multi_arm(2)
    pop = np.zeros((3, 2, 20))
    pop[..., 3:9] = [1, 0, 0, 0, 1, 0]
    pop[..., 13:19] = [1, 0, 0, 0, 1, 0]
    eef = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
    pop[:, -1, 0:3] = eef[0] + np.array([[0.03, 0, 0], [0, 0, 0], [0, 0.01, 0]])
    pop[:, -1, 10:13] = eef[1] + np.array([[0, 0.04, 0], [0, 0, 0.02], [0, 0, 0]])
    np.testing.assert_allclose(
        member_displacements(pop, eef, layout), [0.05, 0.02, 0.01], atol=1e-12
    )
    assert displacement_diagnostic(pop, eef, 0, layout).rank == 2.0


def test_bad_inputs_raise_value_errors_naming_the_problem():
    pop = hand_built_population()
    with pytest.raises(ValueError, match="eef_position must have shape"):
        displacement_diagnostic(pop, np.zeros(2), 0)
    with pytest.raises(ValueError, match=r"in \[0, 4\]"):
        displacement_diagnostic(pop, EEF, 5)
    with pytest.raises(ValueError, match="integer"):
        displacement_diagnostic(pop, EEF, np.array(1.0))
    with pytest.raises(ValueError, match="one index per population"):
        displacement_diagnostic(np.stack([pop, pop]), np.stack([EEF, EEF]), np.array([0]))
    with pytest.raises(ValueError, match="action dimension 7"):
        displacement_diagnostic(pop[..., :7], EEF, 0)
    bad = pop.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        displacement_diagnostic(bad, EEF, 0)


class HandBuiltSampler:
    """A population sampler returning :func:`hand_built_population` placed at the observed
    end-effector position, so the expected diagnostic is known."""

    n_obs_steps = 2
    n_action_steps = 3
    action_dim = 10
    input_features: ClassVar[dict[str, tuple[int, ...]]] = {"observation.state": (9,)}

    def sample(self, observation, n, generator=None) -> Population:
        state = observation["observation.state"]  # (B, n_obs_steps, 9)
        eef = state[:, -1, :3].double().numpy()
        pops = np.stack([hand_built_population() - np.r_[EEF, np.zeros(7)] for _ in eef])
        pops[..., :3] += eef[:, None, None, :]
        full = np.concatenate([pops[:, :, :1], pops], axis=2)  # one observed step first
        return Population(torch.from_numpy(full).float(), slice(1, 1 + self.n_action_steps))


def observation(eef: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "robot0_eef_pos": eef.astype(np.float32),
        "robot0_eef_quat": np.array([1, 0, 0, 0], np.float32),
        "robot0_gripper_qpos": np.array([0.04, -0.04], np.float32),
    }


def test_policy_records_carry_the_diagnostic_of_their_decision():
    policy = SelectionPolicy(HandBuiltSampler(), KDPESelector(), population_size=5)
    policy.reset(seed=3)
    eef = np.array([0.2, 0.1, 1.0])
    for _ in range(4):  # decisions at steps 0 and 3
        policy.act(observation(eef))
    assert [r.env_step for r in policy.records] == [0, 3]
    for record in policy.records:
        # the record's last actions are the KDE's support: (N, D) -> a (N, 1, D) population
        expected = displacement_diagnostic(
            record.last_actions[:, None, :], eef.astype(np.float32), record.index
        )
        summary = record.summary()
        assert summary["displacement_chosen"] == pytest.approx(DISTANCES[record.index], abs=1e-6)
        assert summary["displacement_rank"] == float(expected.rank)
        assert summary["displacement_rank_normalized"] == float(expected.normalized_rank)
        assert summary["displacement_median"] == pytest.approx(float(expected.median))
        assert summary["displacement_iqr"] == pytest.approx(float(expected.iqr))
        assert summary["displacement_chosen"] == pytest.approx(float(expected.chosen))
