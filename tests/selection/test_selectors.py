"""Selectors: agreement with the reference, behaviour on modes and outliers, batches, errors."""

import numpy as np
import pytest
import torch

from kdpe_gym.selection import (
    ActionLayout,
    KDPEOODSelector,
    KDPESelector,
    TrKDPESelector,
    UniformSelector,
    density,
    make_selector,
)
from tests.selection import reference
from tests.selection.populations import actions_around, multimodal

ARMS = [(0, 3, "rot6d", 9)]


def _trajectories(last_actions, steps, rng, step_std=0.002):
    """(N, T, D) trajectories that drift smoothly towards the given last actions."""
    n = len(last_actions)
    traj = np.repeat(last_actions[:, None, :], steps, axis=1).copy()
    ramp = np.linspace(0.05, 0.0, steps)[None, :, None]
    traj[:, :, :3] += ramp * np.array([1.0, 0.0, 0.0]) + rng.normal(0, step_std, (n, steps, 3))
    return traj


def test_kdpe_scores_are_last_action_densities():
    rng = np.random.default_rng(0)
    pop = _trajectories(multimodal(rng), 8, rng)
    sel = KDPESelector().select(pop)
    np.testing.assert_allclose(sel.scores, reference.density(pop[:, -1], ARMS), rtol=1e-9)
    assert sel.index == int(np.argmax(sel.scores))
    assert sel.method == "kdpe"


def test_kdpe_picks_major_mode_and_ood_picks_outlier():
    rng = np.random.default_rng(1)
    last = multimodal(rng, sizes=(30, 12), n_outliers=4)
    pop = _trajectories(last, 8, rng)
    assert KDPESelector().select(pop).index < 30
    assert KDPEOODSelector().select(pop).index >= 42


def test_tr_kdpe_matches_reference_values():
    rng = np.random.default_rng(2)
    pop = _trajectories(multimodal(rng, sizes=(10, 5), n_outliers=2), 4, rng)
    sel = TrKDPESelector().select(pop)
    np.testing.assert_allclose(sel.scores, reference.trajectory_log_density(pop, ARMS), rtol=1e-9)
    assert sel.index == int(np.argmax(sel.scores))


def test_tr_kdpe_ranks_mid_way_jump_below_smooth_trajectory():
    rng = np.random.default_rng(3)
    steps = 8
    last = actions_around(rng, 20, [0.1, 0.0, 0.9], [np.pi, 0, 0], -1.0, pos_std=0.005)
    pop = _trajectories(last, steps, rng)
    # The member KDPE would choose leaves the flow mid-way and comes back: its last action is
    # still the most representative, so KDPE keeps choosing it, while Tr-KDPE ranks it last.
    jumper = KDPESelector().select(pop).index
    pop[jumper, 3:5, :3] += np.array([0.0, 0.3, 0.0])
    assert KDPESelector().select(pop).index == jumper
    scores = TrKDPESelector().select(pop).scores
    smooth = [i for i in range(len(pop)) if i != jumper]
    assert scores[jumper] < scores[smooth].min()
    assert TrKDPESelector().select(pop).index != jumper


def test_single_step_tr_kdpe_equals_log_density():
    rng = np.random.default_rng(4)
    pop = multimodal(rng)[:, None, :]
    np.testing.assert_allclose(
        TrKDPESelector().select(pop).scores, np.log(density(pop[:, 0])), rtol=1e-12
    )


def test_batched_population_equals_per_item():
    rng = np.random.default_rng(5)
    batch = np.stack([_trajectories(multimodal(rng), 8, rng) for _ in range(3)])
    for selector in (KDPESelector(), KDPEOODSelector(), TrKDPESelector()):
        out = selector.select(batch)
        assert out.index.shape == (3,) and out.scores.shape == (3, batch.shape[1])
        for b in range(3):
            single = selector.select(batch[b])
            assert out.index[b] == single.index
            np.testing.assert_allclose(out.scores[b], single.scores, rtol=1e-12)
        np.testing.assert_array_equal(out.take(batch), batch[np.arange(3), out.index])


def test_torch_population_gives_torch_results():
    rng = np.random.default_rng(6)
    pop = _trajectories(multimodal(rng), 8, rng)
    t = torch.tensor(pop, dtype=torch.float32)
    out = KDPESelector().select(t)
    assert isinstance(out.index, int) and isinstance(out.scores, torch.Tensor)
    assert out.index == KDPESelector().select(pop).index
    torch.testing.assert_close(out.take(t), t[out.index])
    batched = TrKDPESelector().select(t[None].repeat(2, 1, 1, 1))
    assert isinstance(batched.index, torch.Tensor) and batched.index.dtype == torch.int64


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_population_stays_on_device():
    rng = np.random.default_rng(7)
    pop = torch.tensor(_trajectories(multimodal(rng), 8, rng), device="cuda")
    out = TrKDPESelector().select(pop[None])
    assert out.scores.device.type == "cuda" and out.index.device.type == "cuda"


def test_uniform_selector_is_seeded_and_uniform():
    pop = np.zeros((10, 8, 10))
    a = [UniformSelector(seed=3).select(pop).index for _ in range(5)]
    b = [UniformSelector(seed=3).select(pop).index for _ in range(5)]
    assert a == b
    sel = UniformSelector(seed=0)
    draws = np.array([sel.select(pop).index for _ in range(5000)])
    counts = np.bincount(draws, minlength=10)
    chi2 = ((counts - 500) ** 2 / 500).sum()
    assert chi2 < 27.9  # 99.9 % quantile of chi-square with 9 degrees of freedom
    out = sel.select(pop, generator=np.random.default_rng(42))
    assert out.index == UniformSelector().select(pop, generator=42).index
    np.testing.assert_allclose(out.scores, 0.1)
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    assert sel.select(pop, generator=g1).index == sel.select(pop, generator=g2).index


def test_kde_selectors_need_two_members():
    with pytest.raises(ValueError, match="at least 2 trajectories"):
        KDPESelector().select(np.ones((1, 8, 10)))


@pytest.mark.parametrize("selector", [KDPESelector(), TrKDPESelector(), UniformSelector()])
def test_bad_population_shapes_and_values(selector):
    with pytest.raises(ValueError, match=r"\(N, T, D\) or \(B, N, T, D\)"):
        selector.select(np.ones((5, 10)))
    pop = np.ones((5, 8, 10))
    pop[2, 4, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN or infinite values \(first at index \(2, 4, 1\)\)"):
        selector.select(pop)


def test_layout_mismatch_names_both_sides():
    with pytest.raises(
        ValueError, match=r"action dimension 7 does not fit the action layout \(D=10"
    ):
        KDPESelector(layout=ActionLayout()).select(np.ones((5, 8, 7)))


def test_make_selector_by_name():
    assert isinstance(make_selector("kdpe"), KDPESelector)
    assert isinstance(make_selector("KDPE_OOD"), KDPEOODSelector)
    assert isinstance(make_selector("tr-kdpe"), TrKDPESelector)
    assert isinstance(make_selector("dp", seed=1), UniformSelector)
    with pytest.raises(ValueError, match="unknown selection method"):
        make_selector("best")
