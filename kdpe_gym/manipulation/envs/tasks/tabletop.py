"""Shared frame of the MimicGen table-top tasks rebuilt for robosuite 1.5.

:class:`TabletopTask` is the robosuite ``ManipulationEnv`` that Coffee, StackThree and
ThreePieceAssembly specialise. It owns what the three have in common and MimicGen wrote three
times: the robot at the table, the table arena with MimicGen's extra ``agentview_full`` camera,
placement of every object by robosuite's own samplers from per-layout bounds, object pose
observables in the ``object`` modality, and MimicGen's sparse reward. A task supplies its objects,
its placement bounds per layout (``D0`` default, ``D1`` where MimicGen has one) and its success
predicate.

Seeding: robosuite 1.5.1's placement samplers and the robot's initial joint noise draw from the
global ``np.random``; this module draws nothing itself, so a caller that scopes the global
generator around ``reset()`` (as the gymnasium wrapper does) gets reproducible scenes.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from robosuite.environments.base import REGISTERED_ENVS
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import MujocoObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.placement_samplers import SequentialCompositeSampler, UniformRandomSampler
from robosuite.utils.transform_utils import convert_quat

TABLE_OFFSET = (0.0, 0.0, 0.8)
"""Table-top centre in the world frame (robosuite's and MimicGen's table tasks)."""

AGENTVIEW_FULL_POSE = (
    (0.753078462147161, 2.062036796036723e-08, 1.5194726087166726),
    (0.6432409286499023, 0.293668270111084, 0.2936684489250183, 0.6432408690452576),
)
"""MimicGen's ``agentview_full`` camera (position, wxyz quaternion): the whole table in view."""


@dataclass(frozen=True)
class PlacementBounds:
    """Uniform initial placement of one object on the table (MimicGen's table frame).

    Attributes:
        x: (low, high) of the x position relative to the table centre, metres.
        y: (low, high) of the y position relative to the table centre, metres.
        yaw: (low, high) of the rotation about z, radians; equal ends fix the yaw.
        z_offset: height above the table top at which the object is dropped, metres.
    """

    x: tuple[float, float]
    y: tuple[float, float]
    yaw: tuple[float, float]
    z_offset: float = 0.0


def canonical_quat_xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternion as robosuite's (x, y, z, w), with the sign fixed to w >= 0.

    q and -q are the same rotation; fixing the sign keeps the ``object`` observation continuous.
    """
    quat = convert_quat(np.asarray(quat_wxyz, dtype=float), to="xyzw")
    return -quat if quat[3] < 0 else quat


class TabletopTask(ManipulationEnv):
    """A MimicGen table-top task on robosuite 1.5 (one arm, sparse reward, placement samplers).

    Takes the keyword arguments of robosuite's built-in table tasks (``robots``,
    ``controller_configs``, ``gripper_types``, ``initialization_noise``, ``use_camera_obs``,
    ``has_renderer``, ``has_offscreen_renderer``, ``camera_names``, ``camera_heights``,
    ``camera_widths``, ``control_freq``, ``horizon``, ``ignore_done``, ``hard_reset``, ...), which
    pass through to ``ManipulationEnv``, plus ``layout``: ``"D0"`` (MimicGen's default
    initial-state distribution) or another name in the task's ``LAYOUTS``.

    Subclass hooks: ``_build_objects`` (the task's objects, named), ``_placement_bounds`` (per
    layout), ``_tracked_bodies`` (bodies whose poses enter the ``object`` observation),
    ``_extra_object_sensors``, ``_reset_task_state`` (joint states after placement),
    ``_configure_arena`` (cameras) and ``_check_success``.
    """

    LAYOUTS: ClassVar[tuple[str, ...]] = ("D0",)

    def __init__(
        self,
        robots: str | list[str],
        layout: str = "D0",
        table_full_size: tuple[float, float, float] = (0.8, 0.8, 0.05),
        table_friction: tuple[float, float, float] = (1.0, 5e-3, 1e-4),
        use_object_obs: bool = True,
        reward_scale: float | None = 1.0,
        reward_shaping: bool = False,
        initialization_noise: Any = "default",
        **kwargs: Any,
    ) -> None:
        if layout not in self.LAYOUTS:
            raise ValueError(
                f"{type(self).__name__} has no layout {layout!r}; choose one of {self.LAYOUTS}"
            )
        if reward_shaping:
            raise ValueError(
                f"{type(self).__name__} defines only MimicGen's sparse success reward; "
                "pass reward_shaping=False"
            )
        if "placement_initializer" in kwargs:
            raise ValueError(
                f"{type(self).__name__} builds its own placement sampler from its layout; "
                "choose the initial-state distribution with layout= instead"
            )
        self.layout = layout
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array(TABLE_OFFSET)
        self.use_object_obs = use_object_obs
        self.reward_scale = reward_scale
        self.reward_shaping = reward_shaping
        self.objects: dict[str, MujocoObject] = {}
        self.obj_body_id: dict[str, int] = {}
        super().__init__(robots=robots, initialization_noise=initialization_noise, **kwargs)

    # ----------------------------------------------------------------------------- task hooks
    def _build_objects(self) -> dict[str, MujocoObject]:
        """The task's objects keyed by their names (called on every model load)."""
        raise NotImplementedError(f"{type(self).__name__} must define _build_objects")

    def _placement_bounds(self) -> dict[str, PlacementBounds]:
        """Initial placement per object name for ``self.layout``; objects are placed in order."""
        raise NotImplementedError(f"{type(self).__name__} must define _placement_bounds")

    def _tracked_bodies(self) -> dict[str, str]:
        """Observation name -> MuJoCo body name of every pose in the ``object`` observation.

        Default: each task object's root body under the object's name.
        """
        return {name: obj.root_body for name, obj in self.objects.items()}

    def _extra_object_sensors(self) -> list[Callable[[dict], np.ndarray]]:
        """Further ``object``-modality sensors appended after the poses (e.g. a joint angle)."""
        return []

    def _reset_task_state(self) -> None:
        """Set task joints (e.g. a hinge) after the objects are placed; default: nothing."""

    def _configure_arena(self, arena: TableArena) -> None:
        """Add MimicGen's ``agentview_full`` camera; tasks may also move ``agentview``."""
        pos, quat = AGENTVIEW_FULL_POSE
        arena.set_camera(camera_name="agentview_full", pos=list(pos), quat=list(quat))

    def _use_full_table_agentview(self, arena: TableArena) -> None:
        """Swap ``agentview`` and ``agentview_full``, as MimicGen does for wide layouts."""
        view = arena.worldbody.find("./camera[@name='agentview']")
        if view is None:
            raise ValueError("the table arena has no 'agentview' camera to widen")
        old_pos, old_quat = view.get("pos"), view.get("quat")
        pos, quat = AGENTVIEW_FULL_POSE
        arena.set_camera(camera_name="agentview", pos=list(pos), quat=list(quat))
        arena.set_camera(
            camera_name="agentview_full",
            pos=[float(v) for v in old_pos.split()],
            quat=[float(v) for v in old_quat.split()],
        )

    # ------------------------------------------------------------------------ robosuite hooks
    def reward(self, action: np.ndarray | None = None) -> float:
        """MimicGen's sparse reward: ``reward_scale`` (or 1) when the task succeeds, else 0."""
        reward = 1.0 if self._check_success() else 0.0
        return reward * self.reward_scale if self.reward_scale is not None else reward

    def _load_model(self) -> None:
        """Robot at the table, table arena, the task's objects and their placement sampler."""
        super()._load_model()
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](self.table_full_size[0]))
        arena = TableArena(
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
        )
        arena.set_origin([0, 0, 0])
        self._configure_arena(arena)
        self.objects = self._build_objects()
        self.placement_initializer = self._build_placement_initializer()
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=list(self.objects.values()),
        )

    def _build_placement_initializer(self) -> SequentialCompositeSampler:
        """One robosuite ``UniformRandomSampler`` per object, chained so none overlap."""
        bounds = self._placement_bounds()
        missing = set(self.objects) - set(bounds)
        if missing:
            raise ValueError(
                f"{type(self).__name__} layout {self.layout!r} has no placement bounds for "
                f"{sorted(missing)}; add them to _placement_bounds"
            )
        composite = SequentialCompositeSampler(name="ObjectSampler")
        for name, bound in bounds.items():
            composite.append_sampler(
                UniformRandomSampler(
                    name=f"{name}_sampler",
                    mujoco_objects=self.objects[name],
                    x_range=bound.x,
                    y_range=bound.y,
                    rotation=bound.yaw,
                    rotation_axis="z",
                    ensure_object_boundary_in_range=False,
                    ensure_valid_placement=True,
                    reference_pos=self.table_offset,
                    z_offset=bound.z_offset,
                )
            )
        return composite

    def _setup_references(self) -> None:
        """Body ids of the tracked bodies, keyed by observation name."""
        super()._setup_references()
        self.obj_body_id = {
            name: self.sim.model.body_name2id(body) for name, body in self._tracked_bodies().items()
        }

    def _reset_internal(self) -> None:
        """Place every object with the sampler (unless deterministic), then the task joints."""
        super()._reset_internal()
        if not self.deterministic_reset:
            for pos, quat, obj in self.placement_initializer.sample().values():
                self.sim.data.set_joint_qpos(
                    obj.joints[0], np.concatenate([np.array(pos), np.array(quat)])
                )
        self._reset_task_state()
        self.sim.forward()

    def _setup_observables(self) -> OrderedDict:
        """Robot observables plus, per tracked body, ``{name}_pos``, ``{name}_quat`` (xyzw,
        w >= 0) and ``gripper_to_{name}``, then the task's extra sensors; all in the ``object``
        modality, so robosuite concatenates them into ``object-state`` in this order."""
        observables = super()._setup_observables()
        if not self.use_object_obs:
            return observables
        modality = "object"
        arm_prefix = self._get_arm_prefixes(self.robots[0], include_robot_name=False)[0]
        full_prefix = self._get_arm_prefixes(self.robots[0])[0]
        sensors: list[Callable[[dict], np.ndarray]] = []
        for name in self.obj_body_id:
            sensors += self._pose_sensors(name, modality)
            sensors.append(
                self._get_obj_eef_sensor(
                    full_prefix, f"{name}_pos", f"{arm_prefix}gripper_to_{name}", modality
                )
            )
        sensors += self._extra_object_sensors()
        for s in sensors:
            observables[s.__name__] = Observable(
                name=s.__name__, sensor=s, sampling_rate=self.control_freq
            )
        return observables

    def _pose_sensors(self, name: str, modality: str) -> list[Callable[[dict], np.ndarray]]:
        """World position and canonical quaternion sensors of the tracked body ``name``."""
        body_id = self.obj_body_id[name]

        @sensor(modality=modality)
        def pos(obs_cache: dict) -> np.ndarray:
            return np.array(self.sim.data.body_xpos[body_id])

        @sensor(modality=modality)
        def quat(obs_cache: dict) -> np.ndarray:
            return canonical_quat_xyzw(self.sim.data.body_xquat[body_id])

        pos.__name__ = f"{name}_pos"
        quat.__name__ = f"{name}_quat"
        return [pos, quat]

    # ---------------------------------------------------------------------------- predicates
    def _is_grasped(self, obj: MujocoObject) -> bool:
        """Whether the robot's gripper pads both touch ``obj`` (robosuite's grasp test)."""
        return bool(self._check_grasp(gripper=self.robots[0].gripper, object_geoms=obj))

    def _height_above_table(self, name: str) -> float:
        """Height of tracked body ``name`` above the table top, metres."""
        return float(self.sim.data.body_xpos[self.obj_body_id[name]][2] - self.table_offset[2])


# robosuite's metaclass registers every subclass of MujocoEnv by class name; this base is not a
# task of its own, so it must not be constructible through robosuite.make("TabletopTask").
REGISTERED_ENVS.pop(TabletopTask.__name__, None)
