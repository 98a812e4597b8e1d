"""ToolHang success through ``kdpe_gym/ToolHang-v0``: a settled hung tool succeeds, misses fail.

robosuite 1.5.1's ``ToolHang._check_success`` is ``_check_frame_assembled() and
_check_tool_on_frame()``:

* frame assembled: the stand is upright, the frame's tip site is within 5 cm of the stand's base
  geom, and the frame's vertical rod (mount site → intersection site) passes between both pairs
  of opposite mount walls;
* tool on frame: the gripper does not touch the tool, a geom of the tool's large ring (hole 1)
  touches the frame's horizontal bar, the ring centre is within ``inner_radius_1 −
  frame_thickness / 2`` of the bar's line, two opposite ring geoms lie on either side of it, and
  the ring sits between 5 % and 100 % of the way from the bar's free end (hang site) to the
  corner (intersection site).

The success configuration is built from the scene itself: the frame is stood upright in the
stand's mount (rod on the mount's axis, cone tip just above the base plate), the tool's ring is
threaded onto the bar with the handle hanging straight down and the ring's top segment just above
the bar, then the simulation runs with the robot holding still until everything has settled on
its contacts. The contact condition makes stepping necessary: a pose alone is not a success.
"""

from collections.abc import Iterator
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.geometry.rotations import matrix_to_quaternion
from kdpe_gym.manipulation.envs.robosuite_env import RobosuiteTaskEnv
from tests.manipulation.envs.env_checks import hold_still

SEED = 0
DROP_GAP = 5e-4  # objects are placed this far above their supports and fall onto them
SETTLE_STEPS = 20  # 1 s of simulated time at 20 Hz
MORE_STEPS = 80  # at most this many more steps (4 s) if an object is still moving after those
SETTLED_SPEED = 1e-3  # m/s (or rad/s): the largest joint speed of a settled object
# Where along the bar (fraction of hang site → intersection site) the ring is threaded: well
# inside robosuite's (0.05, 1.0) window and clear of the hook at the bar's free end.
RING_FRACTION = 0.3
# The robot starts with its open fingers around the height of the frame's grip once the frame
# stands in the mount; it first retreats this far (up, and back towards its base) and holds there.
RETREAT = np.array([-0.05, -0.05, 0.10])
RETREAT_STEPS = 25


@dataclass(frozen=True)
class HungScene:
    """The settled success configuration and what it took to reach it."""

    qpos: np.ndarray
    qvel: np.ndarray
    infos: list[dict]
    rewards: list[float]
    terminated: list[bool]
    tool_reset_pose: tuple[np.ndarray, np.ndarray]  # where reset put the tool (pos, xyzw)
    max_object_speed: float


def _site(env: RobosuiteTaskEnv, name: str) -> np.ndarray:
    return np.array(env.sim.data.site_xpos[env.sim.model.site_name2id(name)])


def _geom(env: RobosuiteTaskEnv, name: str) -> np.ndarray:
    return np.array(env.sim.data.geom_xpos[env.sim.model.geom_name2id(name)])


def _body(env: RobosuiteTaskEnv, name: str) -> tuple[np.ndarray, np.ndarray]:
    body = env.sim.model.body_name2id(name)
    data = env.sim.data
    return np.array(data.xpos[body]), np.array(data.xmat[body]).reshape(3, 3)


def _quat(rotation: np.ndarray) -> np.ndarray:
    return np.asarray(matrix_to_quaternion(rotation, order="xyzw"))


def _ring_geoms(env: RobosuiteTaskEnv) -> list[str]:
    return [f"tool_hole1_hc_{i}" for i in range(env.robosuite_env.tool_args["ngeoms"])]


def _mount_axis_xy(env: RobosuiteTaskEnv) -> np.ndarray:
    """Centre of the square mount: the mean of its four wall geoms."""
    return np.mean([_geom(env, f"stand_wall{i}") for i in range(4)], axis=0)[:2]


def _bar(env: RobosuiteTaskEnv) -> tuple[np.ndarray, np.ndarray, float]:
    """The frame's bar line as robosuite checks it: free end, unit direction, length."""
    hang = _site(env, "frame_hang_site")
    vector = _site(env, "frame_intersection_site") - hang
    length = float(np.linalg.norm(vector))
    return hang, vector / length, length


def _ring_faces(env: RobosuiteTaskEnv) -> tuple[float, float]:
    """Distances from the ring centre to the inner and outer faces of its box segments."""
    model = env.sim.model
    centre = _site(env, "tool_hole1_center")
    geom = _ring_geoms(env)[0]
    radial = float(np.linalg.norm(_geom(env, geom) - centre))
    half_thickness = float(model.geom_size[model.geom_name2id(geom)][0])  # radial half-size
    return radial - half_thickness, radial + half_thickness


def _insert_frame(env: RobosuiteTaskEnv) -> None:
    """Stand the frame upright in the mount: rod on the mount axis, tip just above the base."""
    model = env.sim.model
    base = model.geom_name2id("stand_base")
    base_top = env.sim.data.geom_xpos[base][2] + model.geom_size[base][2]
    _, stand_rotation = _body(env, "stand_root")
    # Half a turn about the stand's vertical: the bar points away from the robot, and the square
    # rod stays aligned with the square mount (any multiple of 90° would fit it).
    rotation = stand_rotation @ np.diag([-1.0, -1.0, 1.0])
    position, current = _body(env, "frame_root")
    tip = current.T @ (_site(env, "frame_tip_site") - position)  # in the frame's own axes
    target = np.empty(3)
    target[:2] = _mount_axis_xy(env) - (rotation @ tip)[:2]
    target[2] = base_top + DROP_GAP - (rotation @ tip)[2]
    env.set_object_pose("frame", target, _quat(rotation))


def _hang_tool(env: RobosuiteTaskEnv) -> None:
    """Thread the ring onto the bar: ring axis along the bar, handle straight down."""
    hang, along, length = _bar(env)
    tool_position, tool_rotation = _body(env, "tool_root")
    _, ring_rotation = _body(env, "tool_hole1_root")
    centre = _site(env, "tool_hole1_center")
    handle, _ = _body(env, "tool_handle_main")
    # The ring's axis and the ring-to-handle direction in the tool's own axes ...
    axis_local = tool_rotation.T @ ring_rotation[:, 2]
    down_local = tool_rotation.T @ (handle - centre)
    down_local /= np.linalg.norm(down_local)
    local = np.stack([axis_local, down_local, np.cross(axis_local, down_local)], axis=1)
    # ... go to the bar's direction and to straight down.
    down = np.array([0.0, 0.0, -1.0])
    world = np.stack([along, down, np.cross(along, down)], axis=1)
    rotation = world @ local.T
    centre_local = tool_rotation.T @ (centre - tool_position)
    # The segment opposite the handle rests on the bar: its inner face sits on the bar's top.
    inner_face, _ = _ring_faces(env)
    half_bar = env.robosuite_env.frame_args["frame_thickness"] / 2
    target_centre = hang + RING_FRACTION * length * along
    target_centre[2] += half_bar - inner_face + DROP_GAP
    env.set_object_pose("tool", target_centre - rotation @ centre_local, _quat(rotation))


def _object_dofs(env: RobosuiteTaskEnv) -> np.ndarray:
    model = env.sim.model
    dofs = []
    for obj in env.robosuite_env.model.mujoco_objects:
        start = model.jnt_dofadr[model.joint_name2id(obj.joints[0])]
        dofs.extend(range(start, start + 6))
    return np.array(dofs)


def _contacts(env: RobosuiteTaskEnv) -> set[tuple[str, str]]:
    data, model = env.sim.data, env.sim.model
    pairs = set()
    for contact in data.contact[: data.ncon]:
        names = (model.geom_id2name(contact.geom1) or "", model.geom_id2name(contact.geom2) or "")
        pairs.add(tuple(sorted(names)))
    return pairs


def _object_speed(env: RobosuiteTaskEnv) -> float:
    return float(np.abs(env.get_sim_state()[1][_object_dofs(env)]).max())


def _settle(
    env: gym.Env, steps: int, *, until_rest: int = 0
) -> tuple[list[dict], list[float], list[bool]]:
    """Zero the objects' velocities, then step with the robot holding its pose.

    Runs ``steps`` steps, then up to ``until_rest`` more while an object still moves faster than
    ``SETTLED_SPEED`` (the frame can rock within the mount's clearance for a while).
    """
    inner: RobosuiteTaskEnv = env.unwrapped
    qpos, qvel = inner.get_sim_state()
    qvel[_object_dofs(inner)] = 0.0
    inner.set_sim_state(qpos, qvel)
    return hold_still(
        env, steps, extra=until_rest, moving=lambda: _object_speed(inner) >= SETTLED_SPEED
    )


@pytest.fixture(scope="module")
def tool_hang() -> Iterator[gym.Env]:
    env = gym.make("kdpe_gym/ToolHang-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def hung(tool_hang: gym.Env) -> HungScene:
    tool_hang.reset(seed=SEED)
    inner: RobosuiteTaskEnv = tool_hang.unwrapped
    assert not inner.is_success()
    position, _ = inner.eef_pose()
    retreat = inner.hold_action()
    retreat[:3] = position + RETREAT
    for _ in range(RETREAT_STEPS):
        tool_hang.step(retreat)
    tool_position, tool_rotation = _body(inner, "tool_root")
    _insert_frame(inner)
    _hang_tool(inner)
    infos, rewards, terminated = _settle(tool_hang, SETTLE_STEPS, until_rest=MORE_STEPS)
    qpos, qvel = inner.get_sim_state()
    return HungScene(
        qpos=qpos,
        qvel=qvel,
        infos=infos,
        rewards=rewards,
        terminated=terminated,
        tool_reset_pose=(tool_position, _quat(tool_rotation)),
        max_object_speed=_object_speed(inner),
    )


def _restore(env: RobosuiteTaskEnv, scene: HungScene) -> None:
    env.set_sim_state(scene.qpos, scene.qvel)


# --------------------------------------------------------------------------- success


def test_settled_hung_tool_is_a_success(tool_hang: gym.Env, hung: HungScene) -> None:
    inner: RobosuiteTaskEnv = tool_hang.unwrapped
    _restore(inner, hung)
    # Reached through the env's own step: success reported, rewarded and terminating ...
    assert hung.infos[-1]["is_success"] is True
    assert hung.rewards[-1] == 1.0 and hung.terminated[-1]
    assert inner.is_success()
    # ... from the first success step onwards (the hung tool does not slip off).
    first = next(i for i, info in enumerate(hung.infos) if info["is_success"])
    assert all(info["is_success"] for info in hung.infos[first:])
    assert hung.terminated == [info["is_success"] for info in hung.infos]
    # Physically plausible: everything at rest, resting on the contacts robosuite checks.
    assert hung.max_object_speed < SETTLED_SPEED
    contacts = _contacts(inner)
    assert any(
        pair == tuple(sorted((ring, "frame_horizontal_frame")))
        for pair in contacts
        for ring in _ring_geoms(inner)
    )
    assert any("stand_base" in pair and any("frame_tip" in n for n in pair) for pair in contacts)
    touching_robot = {
        pair for pair in contacts if any(n.startswith(("robot0_", "gripper0_")) for n in pair)
    }
    assert not {p for p in touching_robot if any(n.startswith(("frame_", "tool_")) for n in p)}
    # The tool hangs below the bar, the frame stands in the mount.
    _, along, _ = _bar(inner)
    centre = _site(inner, "tool_hole1_center")
    handle, _ = _body(inner, "tool_handle_main")
    assert handle[2] < centre[2] - 0.05
    assert abs(along[2]) < np.sin(np.deg2rad(5))  # the bar is (nearly) horizontal
    rod = _site(inner, "frame_intersection_site") - _site(inner, "frame_mount_site")
    assert rod[2] / np.linalg.norm(rod) > np.cos(np.deg2rad(5))
    assert np.linalg.norm(_site(inner, "frame_mount_site")[:2] - _mount_axis_xy(inner)) < 0.005


def test_success_holds_while_the_robot_keeps_still(tool_hang: gym.Env, hung: HungScene) -> None:
    _restore(tool_hang.unwrapped, hung)
    infos, _, terminated = _settle(tool_hang, 5)
    assert all(info["is_success"] for info in infos) and all(terminated)


# --------------------------------------------------------------------------- near misses


def test_tool_left_on_the_table_beside_the_inserted_frame(
    tool_hang: gym.Env, hung: HungScene
) -> None:
    """A settled near miss: the frame is assembled, the tool lies where reset put it."""
    inner: RobosuiteTaskEnv = tool_hang.unwrapped
    _restore(inner, hung)
    inner.set_object_pose("tool", *hung.tool_reset_pose)
    infos, rewards, terminated = _settle(tool_hang, SETTLE_STEPS, until_rest=MORE_STEPS)
    assert not any(info["is_success"] for info in infos)
    assert not any(terminated) and rewards[-1] == 0.0
    assert _object_speed(inner) < SETTLED_SPEED
    assert inner.robosuite_env._check_frame_assembled()
    assert not inner.is_success()


def _shift_tool_beside_the_bar(env: RobosuiteTaskEnv) -> None:
    """Move the ring sideways (horizontal, across the bar) until the bar is clear of it."""
    _, along, _ = _bar(env)
    sideways = np.cross([0.0, 0.0, 1.0], along)
    sideways /= np.linalg.norm(sideways)
    _, outer_face = _ring_faces(env)
    clearance = outer_face + env.robosuite_env.frame_args["frame_thickness"] / 2 + DROP_GAP
    position, _ = _body(env, "tool_root")
    env.set_object_pose("tool", position + clearance * sideways)


def _slide_tool_off_the_free_end(env: RobosuiteTaskEnv) -> None:
    """Move the ring along the bar past its free end (beyond the hook)."""
    hang, along, _ = _bar(env)
    centre = _site(env, "tool_hole1_center")
    ring_half_height = env.robosuite_env.tool_args["height_1"]
    past = np.dot(centre - hang, along) + ring_half_height + DROP_GAP
    position, _ = _body(env, "tool_root")
    env.set_object_pose("tool", position - past * along)


@pytest.mark.parametrize(
    "move", [_shift_tool_beside_the_bar, _slide_tool_off_the_free_end], ids=lambda f: f.__name__
)
def test_tool_next_to_the_bar_is_not_a_success(tool_hang: gym.Env, hung: HungScene, move) -> None:
    """Snapshot near misses: the tool at the hanging height but not threaded on the bar."""
    inner: RobosuiteTaskEnv = tool_hang.unwrapped
    _restore(inner, hung)
    move(inner)
    rs = inner.robosuite_env
    assert rs._check_frame_assembled() and not rs._check_tool_on_frame()
    assert not inner.is_success()
    ring_on_bar = {tuple(sorted((g, "frame_horizontal_frame"))) for g in _ring_geoms(inner)}
    assert not ring_on_bar & _contacts(inner)
    _, _, terminated, _, info = tool_hang.step(inner.hold_action())
    assert info["is_success"] is False and not terminated


def _lift_out_of_the_mount(env: RobosuiteTaskEnv) -> np.ndarray:
    """Raise the frame by robosuite's 5 cm insertion tolerance: the rod is in line, not in."""
    return np.array([0.0, 0.0, 0.05])


def _stand_beside_the_mount(env: RobosuiteTaskEnv) -> np.ndarray:
    """Move the rod off the mount axis, towards the stand's centre, by the mount's width plus
    the rod's thickness: the tip is still close to the base, the rod is outside the walls."""
    stand_centre, _ = _body(env, "stand_root")
    towards_centre = np.append(stand_centre[:2] - _mount_axis_xy(env), 0.0)
    towards_centre /= np.linalg.norm(towards_centre)
    width = env.robosuite_env.stand_args["mount_width"]
    return (width + env.robosuite_env.frame_args["frame_thickness"]) * towards_centre


@pytest.mark.parametrize(
    "offset", [_lift_out_of_the_mount, _stand_beside_the_mount], ids=lambda f: f.__name__
)
def test_frame_not_inserted_is_not_a_success(tool_hang: gym.Env, hung: HungScene, offset) -> None:
    """Snapshot near misses: frame and hung tool moved together, so only the frame is wrong."""
    inner: RobosuiteTaskEnv = tool_hang.unwrapped
    _restore(inner, hung)
    shift = offset(inner)
    for name in ("frame", "tool"):
        position, rotation = inner.object_poses()[name]
        inner.set_object_pose(name, position + shift, _quat(rotation))
    rs = inner.robosuite_env
    assert rs._check_tool_on_frame() and not rs._check_frame_assembled()
    assert not inner.is_success()
    walls = {f"stand_wall{i}" for i in range(4)}
    frame_on_walls = {p for p in _contacts(inner) if walls & set(p) and "frame" in " ".join(p)}
    assert not frame_on_walls  # the moved frame does not intersect the mount
    _, _, terminated, _, info = tool_hang.step(inner.hold_action())
    assert info["is_success"] is False and not terminated
