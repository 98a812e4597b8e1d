"""The planner's box model of each hand against the hand's compiled MJCF, by ray casts."""

from __future__ import annotations

import pytest

from kdpe_gym.grasping.gripper import HANDS
from kdpe_gym.grasping.scene import measure_hand_front

# Widths the planner opens to: fully open (partial views) down to a narrowed 2 cm.
WIDTH_FRACTIONS = (1.0, 0.8, 0.55, 0.25)


@pytest.mark.parametrize("name", sorted(HANDS))
@pytest.mark.parametrize("fraction", WIDTH_FRACTIONS)
def test_nothing_of_the_hand_lies_in_the_planners_free_closing_region(name, fraction) -> None:
    """Between the pads, the hand's first surface behind the fingertips must be at least
    ``finger_depth`` back, or a grasp the planner deems free hits the object with a knuckle
    (the 2F-85's inner knuckles reach 41.5 mm behind the pads' end beside the pads when fully
    open; a 45 mm model let them touch the top of an upright box by 2.7 mm)."""
    hand = HANDS[name]
    free, _ = measure_hand_front(fraction * hand.geometry.max_width, hand)
    assert free >= hand.geometry.finger_depth, (free, hand.geometry.finger_depth)


@pytest.mark.parametrize("name", sorted(HANDS))
def test_the_modelled_fingertip_front_is_where_the_fingers_end(name) -> None:
    """The table check and the closing region start at the modelled fingertip front; a finger
    reaching further (the 2F-85's fingertip is 2 mm beyond its pad) would meet the table or the
    object unchecked. 0.1 mm: the ray grid's resolution is 0.5 mm across, exact along x."""
    hand = HANDS[name]
    _, overshoot = measure_hand_front(hand.geometry.max_width, hand)
    assert -0.001 <= overshoot <= 1e-4, overshoot
