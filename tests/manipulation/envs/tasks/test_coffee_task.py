"""Coffee: success predicate, near misses, lid hinge, pod insertion clearance, observations."""

from collections.abc import Iterator

import numpy as np
import pytest

from kdpe_gym.manipulation.envs.tasks.coffee import Coffee
from kdpe_gym.manipulation.envs.tasks.objects import (
    HOLDER_INNER_RADIUS,
    HOLDER_RING_GEOMS,
    LID_OPEN_ANGLE,
    POD_HALF_HEIGHT,
    POD_RADIUS,
)
from tests.manipulation.envs.tasks.headless import make_task

FLOOR_REST_HEIGHT = 0.007
"""Pod centre above the holder centre when it rests on the holder floor (-0.016 + 0.0231 m)."""


@pytest.fixture(scope="module")
def env() -> Iterator[Coffee]:
    task = make_task("Coffee")
    yield task
    task.close()


@pytest.fixture
def fresh(env: Coffee) -> Coffee:
    env.reset()
    return env


def _holder(env: Coffee) -> np.ndarray:
    return env.sim.data.body_xpos[env.obj_body_id["coffee_pod_holder"]].copy()


def _pod(env: Coffee) -> np.ndarray:
    return env.sim.data.body_xpos[env.obj_body_id["coffee_pod"]].copy()


def _put_pod(env: Coffee, position: np.ndarray) -> None:
    joint = env.coffee_pod.joints[0]
    env.sim.data.set_joint_qpos(joint, np.concatenate([position, [1.0, 0.0, 0.0, 0.0]]))
    env.sim.data.set_joint_qvel(joint, np.zeros(6))
    env.sim.forward()


def _set_lid(env: Coffee, angle: float) -> None:
    env.sim.data.qpos[env.hinge_qpos_addr] = angle
    env.sim.forward()


def _hold(env: Coffee, steps: int) -> None:
    for _ in range(steps):
        env.step(np.zeros(env.action_dim))


def test_reset_matches_mimicgen_d0(fresh: Coffee) -> None:
    assert fresh.hinge_angle() == pytest.approx(LID_OPEN_ANGLE)
    machine = fresh.sim.data.body_xpos[fresh.obj_body_id["coffee_machine"]]
    assert machine[:2] == pytest.approx([0.0, -0.1], abs=1e-6)
    pod = _pod(fresh)
    assert -0.13 <= pod[0] <= -0.07 and 0.17 <= pod[1] <= 0.23
    assert pod[2] == pytest.approx(0.8 + POD_HALF_HEIGHT, abs=2e-3)
    assert not fresh._check_success()


def test_success_with_pod_in_holder_and_lid_closed(fresh: Coffee) -> None:
    _put_pod(fresh, _holder(fresh) + np.array([0.0, 0.0, FLOOR_REST_HEIGHT + 0.005]))
    _set_lid(fresh, 0.0)
    _hold(fresh, 5)
    assert fresh._check_success()
    assert fresh.reward() == 1.0


@pytest.mark.parametrize(
    ("name", "pod_offset", "lid_angle"),
    [
        ("pod beside the holder", [0.03, 0.0, FLOOR_REST_HEIGHT], 0.0),
        ("pod off-centre by more than r_holder - r_pod", [0.006, 0.0, FLOOR_REST_HEIGHT], 0.0),
        ("lid open", [0.0, 0.0, FLOOR_REST_HEIGHT], LID_OPEN_ANGLE),
        ("lid ajar at 20 degrees", [0.0, 0.0, FLOOR_REST_HEIGHT], np.deg2rad(20.0)),
        ("pod sitting on the rim", [0.0, 0.0, 0.028 + POD_HALF_HEIGHT], 0.0),
    ],
)
def test_near_misses_fail(fresh: Coffee, name: str, pod_offset: list, lid_angle: float) -> None:
    _put_pod(fresh, _holder(fresh) + np.array(pod_offset))
    _set_lid(fresh, lid_angle)
    assert not fresh._check_success(), name


def test_pod_drops_into_holder_through_its_clearance(fresh: Coffee) -> None:
    # MimicGen's radii leave 0.67 mm of play; the ring's inner apothem must still exceed the pod.
    assert HOLDER_INNER_RADIUS * np.cos(np.pi / HOLDER_RING_GEOMS) > POD_RADIUS
    _put_pod(fresh, _holder(fresh) + np.array([0.0, 0.0, 0.06]))
    _hold(fresh, 20)
    relative = _pod(fresh) - _holder(fresh)
    assert relative[2] == pytest.approx(FLOOR_REST_HEIGHT, abs=1.5e-3)
    assert np.linalg.norm(relative[:2]) < 1e-3
    assert fresh._check_pod_in_holder()


def test_pod_off_the_axis_by_3mm_lands_on_the_rim(fresh: Coffee) -> None:
    _put_pod(fresh, _holder(fresh) + np.array([0.003, 0.0, 0.06]))
    _hold(fresh, 20)
    assert (_pod(fresh) - _holder(fresh))[2] > 0.028  # bottom on the rim, not inside


def test_open_lid_stays_open(fresh: Coffee) -> None:
    _hold(fresh, 20)
    assert fresh.hinge_angle() > np.deg2rad(110.0)


def test_lid_closes_under_a_push_and_completes_the_task(fresh: Coffee) -> None:
    _put_pod(fresh, _holder(fresh) + np.array([0.0, 0.0, FLOOR_REST_HEIGHT + 0.005]))
    _hold(fresh, 5)
    lid_body = fresh.obj_body_id["coffee_machine_lid"]
    axis = fresh.sim.data.xaxis[fresh.sim.model.joint_name2id(fresh.hinge_joint)].copy()
    fresh.sim.data.xfrc_applied[lid_body, 3:] = -0.05 * axis  # torque tipping the lid forward
    _hold(fresh, 3)
    fresh.sim.data.xfrc_applied[lid_body] = 0.0
    _hold(fresh, 20)
    assert abs(fresh.hinge_angle()) < np.deg2rad(2.0)
    assert fresh._check_success()


def test_object_observation_layout(fresh: Coffee) -> None:
    obs = fresh._get_observations(force_update=True)
    names = ["coffee_pod", "coffee_machine", "coffee_pod_holder", "coffee_machine_lid"]
    for name in names:
        assert obs[f"{name}_pos"].shape == (3,)
        assert obs[f"{name}_quat"].shape == (4,) and obs[f"{name}_quat"][3] >= 0
        assert obs[f"gripper_to_{name}"].shape == (3,)
    assert np.ravel(obs["hinge_angle"]) == pytest.approx([LID_OPEN_ANGLE])
    assert obs["object-state"].shape == (4 * 10 + 1,)
    assert obs["object-state"][-1] == pytest.approx(LID_OPEN_ANGLE)
