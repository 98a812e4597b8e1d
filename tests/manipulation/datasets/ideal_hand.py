"""An operator following waypoints with a hand that is always exactly where it is commanded."""

from __future__ import annotations

import numpy as np

from kdpe_gym.manipulation.datasets.experts.operators import Operator
from kdpe_gym.manipulation.datasets.experts.waypoints import Waypoint, WaypointFollower


def steps_to_reach(operator: Operator, waypoint: Waypoint, seed: int) -> int:
    """Control steps ``operator`` takes to follow ``waypoint`` from the origin (rotation I).

    No physics: the hand is where the last action put it, so the count is the operator's own
    speed plus any pause it makes (drawn from ``seed``).
    """
    sent: list[np.ndarray] = []

    def step(action: np.ndarray) -> bool:
        sent.append(action)
        return True

    follower = WaypointFollower(
        step,
        lambda: sent[-1][:3].astype(np.float64) if sent else np.zeros(3),
        np.zeros(3),
        np.eye(3),
        operator,
        np.random.default_rng(seed),
    )
    assert follower.go(waypoint)
    return len(sent)
