"""The action layouts of the manipulation envs and their datasets, declared once.

Both are :class:`~kdpe_gym.selection.layout.ActionLayout` values (the selection package's model
of where position, rotation and gripper sit in an action vector), so the env, the dataset
converters and the KDPE selectors read the same slots:

- :data:`ABSOLUTE_ACTION_LAYOUT`, the ``abs_rot6d`` action of the envs and the ``action``
  feature of every dataset: position (3) | rotation 6D (6) | gripper (1), world frame;
- :data:`OSC_ACTION_LAYOUT`, robosuite's operational-space command and robomimic's ``actions``
  / ``actions_abs``: position (3) | axis-angle (3) | gripper (1), as a delta or absolute pose.
"""

from __future__ import annotations

from kdpe_gym.selection.layout import ROTATION_SIZES, ActionLayout, ArmLayout

ABSOLUTE_ACTION_LAYOUT: ActionLayout = ActionLayout()
"""The 10-D ``abs_rot6d`` action: position | rotation 6D (first two rows) | gripper."""

OSC_ACTION_LAYOUT: ActionLayout = ActionLayout.single_arm("axis_angle")
"""The 7-D OSC action: position (or its delta) | axis-angle (or its delta) | gripper."""


def arm_slices(arm: ArmLayout) -> tuple[slice, slice, slice]:
    """The position, rotation and gripper slices of one arm (for indexing action vectors).

    Raises:
        ValueError: the arm has no gripper slot (every manipulation action here has one).
    """
    if arm.gripper is None:
        raise ValueError(f"arm {arm.describe()} has no gripper slot")
    return (
        slice(arm.position, arm.position + 3),
        slice(arm.rotation, arm.rotation + ROTATION_SIZES[arm.rotation_repr]),
        slice(arm.gripper, arm.gripper + 1),
    )
