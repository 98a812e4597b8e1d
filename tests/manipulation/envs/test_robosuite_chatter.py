"""robosuite's routine notices stay out of our output; its real warnings and ours do not."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap

import pytest

from kdpe_gym.manipulation.envs.controllers import robot_body_parts, robot_controller_config
from kdpe_gym.manipulation.envs.robosuite_logging import IMPORT_NOTICES, ROBOSUITE_LOGGER

# A fresh interpreter, so robosuite's import-time notices are part of what is captured.
MAKE_AND_STEP = textwrap.dedent(
    """
    import gymnasium as gym
    import numpy as np
    import kdpe_gym

    for mode in ("delta", "abs_rot6d"):
        env = gym.make("kdpe_gym/Lift-v0", action_mode=mode)
        env.reset(seed=0)
        for _ in range(3):
            action = np.zeros(7, np.float32) if mode == "delta" else env.unwrapped.hold_action()
            env.step(action)
        env.close()
    env = gym.make("kdpe_gym/Lift-v0")
    env.reset(seed=1)
    env.unwrapped.render()  # no render_mode: kdpe-gym's own warning must still be printed
    env.close()
    print("done")
    """
)


def test_making_and_stepping_envs_prints_no_robosuite_notice() -> None:
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-c", MAKE_AND_STEP],
        capture_output=True,
        text=True,
        env=env,
        timeout=180,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    output = result.stdout + result.stderr
    assert "[robosuite" not in output, output
    assert "the robot does not have this component" not in output
    assert "Loading controller configuration" not in output
    for notice in IMPORT_NOTICES:
        assert notice not in output
    assert "render() needs render_mode='rgb_array'" in output  # ours is not hidden
    assert result.stdout.strip().splitlines()[-1] == "done"


def test_robosuite_warnings_that_matter_still_reach_the_log(
    caplog: pytest.LogCaptureFixture,
) -> None:
    import robosuite  # noqa: F401  (sets up robosuite's logger)

    logger = logging.getLogger(ROBOSUITE_LOGGER)
    with caplog.at_level(logging.DEBUG, logger=ROBOSUITE_LOGGER):
        logger.warning("simulation diverged at step 3")
        logger.error("bad controller input")
        logger.info("Loading controller configuration from: basic.json")
        logger.warning(IMPORT_NOTICES[0])
    messages = [r.getMessage() for r in caplog.records if r.name == ROBOSUITE_LOGGER]
    assert messages == ["simulation diverged at step 3", "bad controller input"]


def test_controller_config_has_exactly_the_panda_parts() -> None:
    from robosuite.controllers import load_composite_controller_config

    assert robot_body_parts("Panda") == ("right",)
    assert robot_body_parts("Baxter") == ("right", "left")
    basic = load_composite_controller_config(controller="BASIC", robot="Panda")
    delta = robot_controller_config("Panda")
    assert set(delta["body_parts"]) == {"right"}
    assert delta["body_parts"]["right"] == basic["body_parts"]["right"]
    assert {k: v for k, v in delta.items() if k != "body_parts"} == {
        k: v for k, v in basic.items() if k != "body_parts"
    }
    absolute = robot_controller_config("Panda", "absolute")["body_parts"]["right"]
    expected = {**basic["body_parts"]["right"], "input_type": "absolute"}
    assert absolute == {**expected, "input_ref_frame": "world"}


def test_controller_config_rejects_unknown_names() -> None:
    with pytest.raises(ValueError, match="unknown robosuite robot 'Pandaa'"):
        robot_controller_config("Pandaa")
    with pytest.raises(ValueError, match="arm_input"):
        robot_controller_config("Panda", "relative")  # type: ignore[arg-type]
