"""The robosuite controller configuration of the manipulation envs, built once.

Every env (and every robomimic file exported from its datasets) drives the arm with robosuite
1.5's ``BASIC`` composite controller: an OSC_POSE arm and its gripper. Loaded as is, that
config also defines a left arm, torso, head, base and legs; robosuite drops the parts a Panda
does not have and logs five warnings for every env built. :func:`robot_controller_config`
keeps only the parts the robot actually has (same arm controller, same values), so robosuite
has nothing to warn about.
"""

from __future__ import annotations

from typing import Any, Literal

ArmInput = Literal["delta", "absolute"]


def robot_body_parts(robot: str) -> tuple[str, ...] | None:
    """The controllable parts of a fixed-base robosuite robot (its arms: ``("right",)`` for a
    Panda), or ``None`` for a mobile or legged robot, whose parts robosuite sorts out itself."""
    from robosuite.models.robots import create_robot
    from robosuite.robots import ROBOT_CLASS_MAPPING, FixedBaseRobot

    if robot not in ROBOT_CLASS_MAPPING:
        raise ValueError(f"unknown robosuite robot {robot!r}; known: {sorted(ROBOT_CLASS_MAPPING)}")
    if ROBOT_CLASS_MAPPING[robot] is not FixedBaseRobot:
        return None
    return tuple(create_robot(robot).arms)


def robot_controller_config(robot: str, arm_input: ArmInput = "delta") -> dict[str, Any]:
    """robosuite's ``BASIC`` composite controller config, restricted to ``robot``'s parts.

    ``arm_input="delta"`` is robosuite's default OSC delta command in the robot-base frame;
    ``"absolute"`` makes the right arm read absolute world-frame poses (the envs' ``abs_rot6d``
    mode, and the ``env_args`` of exported robomimic files).
    """
    from robosuite.controllers import load_composite_controller_config

    if arm_input not in ("delta", "absolute"):
        raise ValueError(f"arm_input must be 'delta' or 'absolute', got {arm_input!r}")
    config = load_composite_controller_config(controller="BASIC", robot=robot)
    parts = robot_body_parts(robot)
    if parts is not None:
        config["body_parts"] = {
            name: part for name, part in config["body_parts"].items() if name in parts
        }
    if arm_input == "absolute":
        arm = config["body_parts"]["right"]
        arm["input_type"] = "absolute"
        arm["input_ref_frame"] = "world"
    return config
