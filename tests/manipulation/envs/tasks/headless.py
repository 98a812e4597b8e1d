"""The MimicGen tasks built straight through ``robosuite.make``, headless: no viewer, no cameras."""

from __future__ import annotations

from typing import Any

import robosuite

import kdpe_gym.manipulation.envs.tasks  # noqa: F401  (registers the robosuite classes)


def make_task(task: str, **kwargs: Any) -> Any:
    """``robosuite.make(task)`` with a Panda, without renderers or camera observations.

    ``kwargs`` are further ``robosuite.make`` options (they may override these defaults).
    """
    options: dict[str, Any] = dict(
        robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False
    )
    options.update(kwargs)
    return robosuite.make(task, **options)
