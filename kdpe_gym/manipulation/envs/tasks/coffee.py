"""MimicGen's Coffee task rebuilt for robosuite 1.5 (robosuite env name ``Coffee``).

Task:
    Pick the coffee pod, insert it into the machine's pod holder and close the hinged lid.

Randomizations (table frame, metres / radians):
    ``D0`` (default): machine fixed at (0, -0.1) with yaw -pi/6; pod x in [-0.13, -0.07],
    y in [0.17, 0.23], yaw 0. ``D1``: machine x in [0.05, 0.15], y in [-0.2, -0.1],
    yaw in [-pi/6, pi/3]; pod x in [-0.2, 0.05], y in [0.17, 0.3]. The lid always starts open at
    2 pi / 3. The robot's initial joint noise is robosuite's default.

Success (MimicGen's predicate):
    the lid angle is below 15 degrees, and the pod is inside the holder: its centre within
    r_holder - r_pod (0.0295 - 0.0243 m) of the holder axis, its bottom not below the holder's
    bottom and its top not above the lid's bottom face.

Observations (``object`` modality, in this order): position, quaternion (xyzw, w >= 0) and
gripper-to-object vector of the pod, the machine, the pod holder and the lid, then the hinge angle.
The machine and pod are primitive rebuilds; see :mod:`kdpe_gym.manipulation.envs.tasks.objects`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from robosuite.models.objects import MujocoObject
from robosuite.utils.observables import sensor

from kdpe_gym.manipulation.envs.tasks.objects import (
    LID_OPEN_ANGLE,
    POD_HALF_HEIGHT,
    POD_RADIUS,
    CoffeeMachineObject,
    CoffeePodObject,
)
from kdpe_gym.manipulation.envs.tasks.tabletop import PlacementBounds, TabletopTask

LID_CLOSED_TOLERANCE = np.deg2rad(15.0)
"""The lid counts as closed below this hinge angle (MimicGen: 15 degrees)."""

_LAYOUTS = {
    "D0": {
        "coffee_machine": PlacementBounds(
            x=(0.0, 0.0), y=(-0.1, -0.1), yaw=(-np.pi / 6, -np.pi / 6)
        ),
        "coffee_pod": PlacementBounds(x=(-0.13, -0.07), y=(0.17, 0.23), yaw=(0.0, 0.0)),
    },
    "D1": {
        "coffee_machine": PlacementBounds(
            x=(0.05, 0.15), y=(-0.2, -0.1), yaw=(-np.pi / 6, np.pi / 3)
        ),
        "coffee_pod": PlacementBounds(x=(-0.2, 0.05), y=(0.17, 0.3), yaw=(0.0, 0.0)),
    },
}


class Coffee(TabletopTask):
    """Insert the pod into the coffee machine and close the lid (MimicGen Coffee, D0/D1)."""

    LAYOUTS = tuple(_LAYOUTS)

    def _build_objects(self) -> dict[str, MujocoObject]:
        """The machine (placed first: it is the larger obstacle) and the pod."""
        self.coffee_machine = CoffeeMachineObject(name="coffee_machine")
        self.coffee_pod = CoffeePodObject(name="coffee_pod")
        return {"coffee_machine": self.coffee_machine, "coffee_pod": self.coffee_pod}

    def _placement_bounds(self) -> dict[str, PlacementBounds]:
        """MimicGen's Coffee_D0 / Coffee_D1 bounds."""
        return dict(_LAYOUTS[self.layout])

    def _tracked_bodies(self) -> dict[str, str]:
        """Pod, machine, pod holder and lid, as in MimicGen's Coffee observations."""
        return {
            "coffee_pod": self.coffee_pod.root_body,
            "coffee_machine": self.coffee_machine.root_body,
            "coffee_pod_holder": f"{self.coffee_machine.naming_prefix}pod_holder_root",
            "coffee_machine_lid": f"{self.coffee_machine.naming_prefix}lid_main",
        }

    def _setup_references(self) -> None:
        """Address of the lid hinge in ``qpos``."""
        super()._setup_references()
        self.hinge_joint = f"{self.coffee_machine.naming_prefix}lid_main_joint0"
        self.hinge_qpos_addr = self.sim.model.get_joint_qpos_addr(self.hinge_joint)

    def _reset_task_state(self) -> None:
        """The lid starts fully open, resting on its upper limit."""
        self.sim.data.qpos[self.hinge_qpos_addr] = LID_OPEN_ANGLE

    def _extra_object_sensors(self) -> list[Callable[[dict], np.ndarray]]:
        """The lid's hinge angle (radians; 0 = closed)."""

        @sensor(modality="object")
        def hinge_angle(obs_cache: dict) -> np.ndarray:
            return np.array([self.sim.data.qpos[self.hinge_qpos_addr]])

        return [hinge_angle]

    # ---------------------------------------------------------------------------- predicates
    def hinge_angle(self) -> float:
        """Current lid angle in radians (0 closed, 2 pi / 3 fully open)."""
        return float(self.sim.data.qpos[self.hinge_qpos_addr])

    def _check_lid_closed(self) -> bool:
        """MimicGen: the lid is closed when its hinge angle is below 15 degrees."""
        return self.hinge_angle() < LID_CLOSED_TOLERANCE

    def _check_pod_in_holder(self) -> bool:
        """MimicGen: pod centred within r_holder - r_pod, between holder bottom and lid bottom."""
        holder = self.sim.data.body_xpos[self.obj_body_id["coffee_pod_holder"]]
        pod = self.sim.data.body_xpos[self.obj_body_id["coffee_pod"]]
        lid = self.sim.data.body_xpos[self.obj_body_id["coffee_machine_lid"]]
        holder_half = self.coffee_machine.holder_half_size
        centred = np.linalg.norm(pod[:2] - holder[:2]) <= holder_half[0] - POD_RADIUS
        above_bottom = pod[2] - POD_HALF_HEIGHT >= holder[2] - holder_half[2]
        below_lid = pod[2] + POD_HALF_HEIGHT <= lid[2] - self.coffee_machine.lid_half_size[2]
        return bool(centred and above_bottom and below_lid)

    def _check_success(self) -> bool:
        """Lid closed and pod inside the holder."""
        return self._check_lid_closed() and self._check_pod_in_holder()
