"""Waypoint following in the 10-D absolute action mode, shaped by an operator's behaviour.

A task script yields :class:`Waypoint` s (target grip-site pose and gripper command); the
:class:`WaypointFollower` moves the commanded pose towards each one at the operator's speed
(straight line in position, shortest-arc interpolation in rotation), waits until the grip site
is there, holds, and pauses or shakes as the operator does. Large jumps of an absolute
target track slowly in robosuite's OSC, so the command never moves more than one speed step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kdpe_gym.geometry.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rotation_6d,
)
from kdpe_gym.manipulation.datasets.experts.operators import Operator

OPEN = -1.0
CLOSED = 1.0


@dataclass(frozen=True)
class Waypoint:
    """A grip-site target: world position (3,), rotation matrix (3, 3) and gripper command.

    ``hold`` steps are spent at the target once reached (e.g. to let the fingers close);
    ``tolerance`` is the grip-site distance (metres) that counts as reached, waited for at most
    ``settle`` steps; ``speed`` scales the operator's step (slow, careful moves below 1);
    ``steady`` suppresses the operator's jitter (insertions, where a shake would fail);
    ``hesitate=False`` marks a waypoint that continues the previous move (a servo correction, a
    sub-step of one turn), before which an operator does not pause.
    """

    position: np.ndarray
    rotation: np.ndarray
    gripper: float
    hold: int = 0
    tolerance: float = 0.01
    settle: int = 25
    speed: float = 1.0
    steady: bool = False
    hesitate: bool = True


StepFn = Callable[[np.ndarray], bool]
"""Sends one 10-D action to the environment; returns False once the episode has ended."""


class WaypointFollower:
    """Turns waypoints into a stream of 10-D actions for one episode.

    Args:
        step: sends an action; returns False when the episode is over (success, time limit or
            error), which makes :meth:`go` return False too.
        eef_position: reads the grip site's current world position.
        start_position: the grip-site pose at reset, where the command starts.
        start_rotation: its rotation matrix.
        operator: the behaviour (speed, pauses, jitter).
        rng: the episode's generator (see ``operator_rng``).
    """

    def __init__(
        self,
        step: StepFn,
        eef_position: Callable[[], np.ndarray],
        start_position: np.ndarray,
        start_rotation: np.ndarray,
        operator: Operator,
        rng: np.random.Generator,
    ) -> None:
        self._step = step
        self._eef_position = eef_position
        self.position = np.array(start_position, dtype=np.float64)
        self.rotation = np.array(start_rotation, dtype=np.float64)
        self.gripper = OPEN
        self.operator = operator
        self.rng = rng
        self._noise = np.zeros(3)
        self.alive = True

    def _send(self, steady: bool) -> bool:
        op = self.operator
        if op.jitter > 0:
            a = op.jitter_smoothing
            fresh = self.rng.normal(0.0, op.jitter, 3)
            self._noise = a * self._noise + np.sqrt(1.0 - a * a) * fresh
        noise = np.zeros(3) if steady else self._noise
        action = np.concatenate(
            [self.position + noise, matrix_to_rotation_6d(self.rotation), [self.gripper]]
        ).astype(np.float32)
        self.alive = self._step(action)
        return self.alive

    def hold(self, steps: int, *, steady: bool = False) -> bool:
        """Keep commanding the current target for ``steps`` steps."""
        for _ in range(int(steps)):
            if not self._send(steady):
                return False
        return True

    def go(self, waypoint: Waypoint) -> bool:
        """Move to ``waypoint``, wait for the grip site, hold; False once the episode ended."""
        if not self.alive:
            return False
        op = self.operator
        if waypoint.hesitate and op.pause_prob > 0 and self.rng.random() < op.pause_prob:
            low, high = op.pause_steps
            if not self.hold(int(self.rng.integers(low, high + 1)), steady=waypoint.steady):
                return False
        self.gripper = float(waypoint.gripper)
        target_pos = np.asarray(waypoint.position, dtype=np.float64)
        target_rot = np.asarray(waypoint.rotation, dtype=np.float64)
        max_step = op.max_step * waypoint.speed
        max_rot = op.max_rot_step * waypoint.speed
        while True:
            delta = target_pos - self.position
            dist = float(np.linalg.norm(delta))
            rel = matrix_to_axis_angle(target_rot @ self.rotation.T)
            angle = float(np.linalg.norm(rel))
            if dist < 1e-9 and angle < 1e-9:
                break
            self.position = self.position + delta * min(1.0, max_step / max(dist, 1e-12))
            if angle > 1e-9:
                rel = rel * min(1.0, max_rot / angle)
                self.rotation = axis_angle_to_matrix(rel) @ self.rotation
            if not self._send(waypoint.steady):
                return False
        self.position = target_pos.copy()
        self.rotation = target_rot.copy()
        for _ in range(waypoint.settle):
            if np.linalg.norm(self._eef_position() - target_pos) < waypoint.tolerance:
                break
            if not self._send(waypoint.steady):
                return False
        return self.hold(waypoint.hold, steady=waypoint.steady)
