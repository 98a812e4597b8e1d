"""The gripper-mode diagnostic: a hand-built population, the threshold, batches, two arms,
torch input and errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from kdpe_gym.selection import ActionLayout, gripper_mode_diagnostic, member_closes

# Last executed gripper command of each of 5 members; only the last action of a chunk counts.
LAST_GRIPPER = np.array([-1.0, 0.9, -0.2, 0.0, 1.0])
EARLIER_GRIPPER = np.array([1.0, -1.0, 1.0, 1.0, -1.0])  # the opposite: must be ignored


def hand_built_population(steps: int = 3) -> np.ndarray:
    pop = np.zeros((5, steps, 10))
    pop[:, :, 3] = pop[:, :, 7] = 1.0  # identity rotation in 6D
    pop[:, :-1, 9] = EARLIER_GRIPPER[:, None]
    pop[:, -1, 9] = LAST_GRIPPER
    return pop


def test_members_close_above_the_threshold_on_their_last_action() -> None:
    closes = member_closes(hand_built_population())
    # 0.0 is not above the default threshold 0: member 3 stays open.
    np.testing.assert_array_equal(closes, [False, True, False, False, True])
    np.testing.assert_array_equal(
        member_closes(hand_built_population(), threshold=-0.5), [False, True, True, True, True]
    )


@pytest.mark.parametrize(("chosen", "expected"), [(0, False), (1, True), (3, False), (4, True)])
def test_share_and_chosen(chosen: int, expected: bool) -> None:
    diag = gripper_mode_diagnostic(hand_built_population(), chosen)
    assert diag.share == pytest.approx(2 / 5)
    assert bool(diag.chosen_closes) is expected
    assert diag.closes.shape == (5,)


def test_batch_and_torch_input_agree_with_single_populations() -> None:
    pop = hand_built_population()
    flipped = pop.copy()
    flipped[:, -1, 9] = -flipped[:, -1, 9]  # members 0 and 2 close now, 1 and 4 open
    batch = np.stack([pop, flipped])
    diag = gripper_mode_diagnostic(torch.from_numpy(batch), torch.tensor([1, 1]))
    np.testing.assert_allclose(diag.share, [0.4, 0.4])
    np.testing.assert_array_equal(diag.chosen_closes, [True, False])
    for b in range(2):
        single = gripper_mode_diagnostic(batch[b], 2)
        np.testing.assert_array_equal(diag.closes[b], single.closes)


def test_two_arms_close_when_either_gripper_does() -> None:
    layout = ActionLayout.multi_arm(2)
    pop = np.zeros((3, 2, 20))
    pop[..., 3] = pop[..., 7] = pop[..., 13] = pop[..., 17] = 1.0
    pop[:, -1, layout.arms[0].gripper] = [-1.0, 1.0, -1.0]
    pop[:, -1, layout.arms[1].gripper] = [-1.0, -1.0, 1.0]
    np.testing.assert_array_equal(member_closes(pop, layout), [False, True, True])


def test_bad_input_is_named() -> None:
    pop = hand_built_population()
    with pytest.raises(ValueError, match="no gripper"):
        member_closes(pop[..., :9], ActionLayout.multi_arm(1, gripper=False))
    with pytest.raises(ValueError, match=r"\(N, T, D\)"):
        member_closes(pop[0])
    with pytest.raises(ValueError, match=r"in \[0, 4\]"):
        gripper_mode_diagnostic(pop, 5)
    with pytest.raises(ValueError, match="integer"):
        gripper_mode_diagnostic(pop, 1.0)
    with pytest.raises(ValueError, match="one index per population"):
        gripper_mode_diagnostic(np.stack([pop, pop]), [0])
