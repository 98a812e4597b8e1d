"""Scripted experts: one waypoint script per task, driven with an operator's behaviour.

``script_for(task)`` returns the script of a task; :mod:`.operators` defines the ``ph`` and
``mh`` operators; :func:`.rollout.run_expert` records one demonstration.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from kdpe_gym.datasets.experts import (
    can,
    coffee,
    lift,
    square,
    stack,
    stack_three,
    three_piece_assembly,
    tool_hang,
)
from kdpe_gym.datasets.experts.motions import ScriptContext
from kdpe_gym.datasets.experts.waypoints import Waypoint

Script = Callable[[ScriptContext], Iterator[Waypoint]]

SCRIPTS: dict[str, Script] = {
    "Lift": lift.script,
    "Can": can.script,
    "Square": square.script,
    "StackThree": stack_three.script,
    "Stack": stack.script,
    "Coffee": coffee.script,
    "ThreePieceAssembly": three_piece_assembly.script,
    "ToolHang": tool_hang.script,
}
"""Task name (``kdpe_gym.registry``) -> scripted expert."""


def script_for(task: str) -> Script:
    """The scripted expert of ``task``; raises naming the tasks that have one."""
    if task not in SCRIPTS:
        raise ValueError(
            f"no scripted expert for task {task!r}; experts exist for {sorted(SCRIPTS)}"
        )
    return SCRIPTS[task]
