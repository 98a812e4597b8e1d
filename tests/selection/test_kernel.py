"""The kernel and the density against the naive float64 reference, invariance, bad input."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from kdpe_gym.selection import ActionLayout, ArmLayout, Bandwidths, density, log_kernel
from kdpe_gym.selection import kernel as kernel_module
from tests.selection import reference
from tests.selection.populations import multimodal

DEFAULT_ARMS = [(0, 3, "rot6d", 9)]


def test_log_kernel_matches_reference_values():
    rng = np.random.default_rng(0)
    a, b = multimodal(rng)[:20], multimodal(rng)[:15]
    got = log_kernel(a, b)
    assert got.shape == (20, 15) and got.dtype == np.float64
    want = np.log([[reference.kernel(x, y, DEFAULT_ARMS) for y in b] for x in a])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_kernel_normalisation_at_zero_distance():
    # k(a, a) = (2π)^{-7/2} |H|^{-1/2}: the Gaussian normaliser over the 7-D tangent space.
    a = multimodal(np.random.default_rng(1))[:1]
    expected = -3.5 * math.log(2 * math.pi) - 0.5 * math.log(0.05**6 * 0.25**6 * 1.0**2)
    assert log_kernel(a, a)[0, 0] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_density_matches_reference_on_multimodal_populations(seed):
    pop = multimodal(np.random.default_rng(seed), sizes=(25, 10), n_outliers=5)
    np.testing.assert_allclose(density(pop), reference.density(pop, DEFAULT_ARMS), rtol=1e-9)


def test_density_with_custom_bandwidths():
    pop = multimodal(np.random.default_rng(5))
    bw = Bandwidths(pos=0.1, rot=0.5, grip=0.3)
    want = reference.density(pop, DEFAULT_ARMS, sp=0.1, sr=0.5, sg=0.3)
    np.testing.assert_allclose(density(pop, bandwidths=bw), want, rtol=1e-9)


@pytest.mark.parametrize("repr_", ["quat_xyzw", "quat_wxyz", "axis_angle"])
def test_other_rotation_representations(repr_):
    rng = np.random.default_rng(7)
    pop = multimodal(rng, sizes=(10, 5), n_outliers=2)
    rot = Rotation.from_matrix(
        np.stack([pop[:, 3:6], pop[:, 6:9], np.cross(pop[:, 3:6], pop[:, 6:9])], axis=1)
        / np.linalg.norm(pop[:, 3:6], axis=1)[:, None, None]
    )
    block = {
        "quat_xyzw": rot.as_quat(),
        "quat_wxyz": np.roll(rot.as_quat(), 1, axis=1),
        "axis_angle": rot.as_rotvec(),
    }[repr_]
    actions = np.concatenate([pop[:, :3], block, pop[:, 9:]], axis=1)
    layout = ActionLayout.single_arm(rotation_repr=repr_)
    arms = [(0, 3, repr_, actions.shape[1] - 1)]
    np.testing.assert_allclose(
        density(actions, layout=layout), reference.density(actions, arms), rtol=1e-9
    )


def test_two_arm_layout_is_a_product_kernel():
    rng = np.random.default_rng(8)
    left, right = multimodal(rng, (8, 4), 2), multimodal(rng, (8, 4), 2)
    actions = np.concatenate([left, right], axis=1)
    layout = ActionLayout.multi_arm(2)
    assert layout.dim == 20 and layout.tangent_dim == 14
    arms = [(0, 3, "rot6d", 9), (10, 13, "rot6d", 19)]
    np.testing.assert_allclose(density(actions, layout=layout), reference.density(actions, arms))


def test_arm_without_gripper():
    pop = multimodal(np.random.default_rng(9), (8, 4), 2)[:, :9]
    layout = ActionLayout.single_arm(gripper=False)
    arms = [(0, 3, "rot6d", None)]
    np.testing.assert_allclose(density(pop, layout=layout), reference.density(pop, arms))


def test_custom_slot_positions():
    # gripper first, then rotation, then position: any order is describable.
    pop = multimodal(np.random.default_rng(10), (8, 4), 2)
    shuffled = np.concatenate([pop[:, 9:], pop[:, 3:9], pop[:, :3]], axis=1)
    layout = ActionLayout(arms=(ArmLayout(position=7, rotation=1, gripper=0),), dim=10)
    np.testing.assert_allclose(density(shuffled, layout=layout), density(pop))


def test_rigid_transform_invariance():
    rng = np.random.default_rng(11)
    pop = multimodal(rng)
    rot = Rotation.random(random_state=12).as_matrix()
    shift = np.array([3.0, -2.0, 0.5])
    moved = pop.copy()
    moved[:, :3] = pop[:, :3] + shift
    mats = np.stack([pop[:, 3:6], pop[:, 6:9]], axis=1)  # (N, 2, 3) rows of R
    # Left-multiplying R by Q: the rows of Q R are Q applied to the columns... compute fully.
    full = np.stack([mats[:, 0], mats[:, 1], np.cross(mats[:, 0], mats[:, 1])], axis=1)
    left = rot @ full
    moved[:, 3:9] = left[:, :2, :].reshape(-1, 6)
    np.testing.assert_allclose(density(moved), density(pop), rtol=1e-9)


def test_torch_input_stays_torch_and_matches_numpy():
    pop = multimodal(np.random.default_rng(13))
    t32 = torch.tensor(pop, dtype=torch.float32)
    got = density(t32)
    assert isinstance(got, torch.Tensor) and got.dtype == torch.float64
    np.testing.assert_allclose(got.numpy(), density(pop), rtol=1e-4)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_input_stays_on_device():
    pop = torch.tensor(multimodal(np.random.default_rng(14)), device="cuda")
    got = density(pop)
    assert got.device.type == "cuda"
    np.testing.assert_allclose(got.cpu().numpy(), density(pop.cpu().numpy()), rtol=1e-9)


def test_chunked_computation_equals_unchunked(monkeypatch):
    pop = multimodal(np.random.default_rng(15), (40, 20), 6)
    whole = density(pop)
    whole_k = log_kernel(pop, pop[:17])
    monkeypatch.setattr(
        kernel_module, "_CHUNK_BUDGET_BYTES", 7 * 66 * kernel_module._BYTES_PER_PAIR
    )
    assert len(list(kernel_module.row_chunks(66, 66))) > 1
    np.testing.assert_allclose(density(pop), whole, rtol=1e-12)
    np.testing.assert_allclose(log_kernel(pop, pop[:17]), whole_k, rtol=1e-12)


def test_large_population_fits_in_memory():
    # N = 5000 would need ~2.4 GB of float64 temporaries unchunked.
    rng = np.random.default_rng(16)
    pop = multimodal(rng, sizes=(3000, 1900), n_outliers=100)
    rho = density(pop)
    assert rho.shape == (5000,) and np.isfinite(rho).all()
    assert rho[:3000].mean() > rho[-100:].mean()


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.full((4, 10), np.nan), "NaN or infinite"),
        (np.full((4, 10), np.inf), "NaN or infinite"),
        (np.ones((4, 7)), "action dimension 7 does not fit"),
        (np.ones(10), r"shape \(\.\.\., N, D\)"),
    ],
)
def test_bad_input_raises(bad, message):
    with pytest.raises(ValueError, match=message):
        density(bad)


def test_degenerate_rotation_in_population_raises():
    pop = multimodal(np.random.default_rng(17))
    pop[3, 3:9] = 0.0
    with pytest.raises(ValueError, match="degenerate 6D rotation"):
        density(pop)


def test_bandwidths_must_be_positive():
    with pytest.raises(ValueError, match="bandwidth rot"):
        Bandwidths(rot=0.0)


def test_overlapping_layout_is_refused():
    with pytest.raises(ValueError, match="overlap"):
        ActionLayout(arms=(ArmLayout(position=0, rotation=2),), dim=10)
