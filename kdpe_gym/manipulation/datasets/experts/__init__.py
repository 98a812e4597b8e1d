"""Scripted experts: one waypoint script per task, driven with an operator's behaviour.

The registry row of a task names its expert (``TaskSpec.expert``, ``"module:function"``);
``script_for(task)`` resolves it. :mod:`.operators` defines the ``ph`` and ``mh`` operators;
:func:`.rollout.run_expert` records one demonstration.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator

from kdpe_gym.errors import InputError
from kdpe_gym.manipulation.datasets.experts.motions import ScriptContext
from kdpe_gym.manipulation.datasets.experts.waypoints import Waypoint
from kdpe_gym.registry import TASKS, task_spec

Script = Callable[[ScriptContext], Iterator[Waypoint]]


def tasks_with_experts() -> list[str]:
    """The names of the tasks whose registry row names a scripted expert."""
    return sorted(spec.name for spec in TASKS if spec.expert)


def script_for(task: str) -> Script:
    """The scripted expert of ``task``; raises naming the tasks that have one."""
    try:
        spec = task_spec(task)
    except InputError:
        spec = None
    if spec is None or not spec.expert:
        raise InputError(
            f"no scripted expert for task {task!r}; experts exist for {tasks_with_experts()}"
        )
    module, _, function = spec.expert.partition(":")
    return getattr(importlib.import_module(module), function)
