"""Offscreen rendering settings for robosuite scenes.

Software rendering (``MUJOCO_GL=egl`` on Mesa llvmpipe) dominates the cost of image-based CPU
rollouts: one 84×84 frame of a robosuite scene takes ≈ 45 ms with robosuite's defaults and
≈ 13 ms with shadows, reflections and multisampling off. :class:`RenderSettings` names those
three switches. They act in two places, because robosuite rebuilds the model and the render
context at every hard reset:

- multisampling is a property of the offscreen framebuffer, allocated from the *model*
  (``visual/quality/@offsamples``) when the render context is created, so it is written into
  the MJCF (:meth:`RenderSettings.edit_xml`);
- shadows and reflections are flags of the ``MjvScene`` that robosuite creates with each
  render context, so they are set on the live context after every reset
  (:meth:`RenderSettings.apply_to_sim`).

Neither touches physics: the simulation state is identical under any settings.

Processes: an EGL display initialised in one process does not survive ``fork`` (Mesa's
llvmpipe threads are gone in the child, and the child hangs in its first render). Gymnasium's
``AsyncVectorEnv`` makes one env in the parent before starting its workers, so image envs there
need ``context="spawn"`` (or ``"forkserver"``). :func:`ensure_offscreen_rendering_possible`
turns the hang into an error that says so.
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import mujoco

_EGL_MODULE = "robosuite.renderers.context.egl_context"
_inherited_egl_display = False


def _note_inherited_egl_display() -> None:
    """At-fork hook (child side): remember that the parent had initialised an EGL display."""
    global _inherited_egl_display
    module = sys.modules.get(_EGL_MODULE)
    if module is not None and getattr(module, "EGL_DISPLAY", None) is not None:
        _inherited_egl_display = True


os.register_at_fork(after_in_child=_note_inherited_egl_display)


def ensure_offscreen_rendering_possible() -> None:
    """Raise instead of hanging when this process was forked from one that used EGL.

    Raises:
        RuntimeError: the parent process had initialised robosuite's EGL display before
            ``fork``; rendering in this child would deadlock.
    """
    if _inherited_egl_display:
        raise RuntimeError(
            "this process was forked from one that had already initialised EGL rendering, and "
            "EGL does not survive fork (the first render would hang). Start workers with "
            "spawn, e.g. gymnasium.vector.AsyncVectorEnv(fns, context='spawn'), or make image "
            "envs only in the worker processes."
        )


@dataclass(frozen=True)
class RenderSettings:
    """Which costly rendering features an offscreen camera uses.

    Attributes:
        shadows: render shadow maps (``mjRND_SHADOW``).
        reflections: render reflective materials (``mjRND_REFLECTION``).
        multisamples: MSAA samples of the offscreen buffer; ``None`` keeps the model's own
            value (MuJoCo's default is 4).
    """

    shadows: bool = False
    reflections: bool = False
    multisamples: int | None = 0

    def __post_init__(self) -> None:
        if self.multisamples is not None and self.multisamples < 0:
            raise ValueError(
                f"multisamples must be >= 0 or None (keep the model's value), "
                f"got {self.multisamples}"
            )

    @classmethod
    def fast(cls) -> RenderSettings:
        """No shadows, no reflections, no multisampling: the default of this package."""
        return cls(shadows=False, reflections=False, multisamples=0)

    @classmethod
    def robosuite_default(cls) -> RenderSettings:
        """What robosuite renders when left alone (shadows, reflections, the model's MSAA)."""
        return cls(shadows=True, reflections=True, multisamples=None)

    @classmethod
    def resolve(cls, value: RenderSettings | str | None) -> RenderSettings:
        """Accept a :class:`RenderSettings`, ``"fast"``, ``"robosuite"`` or ``None`` (fast)."""
        if value is None or value == "fast":
            return cls.fast()
        if value == "robosuite":
            return cls.robosuite_default()
        if isinstance(value, cls):
            return value
        raise ValueError(
            f"render_settings must be a RenderSettings, 'fast' or 'robosuite', got {value!r}"
        )

    def edit_xml(self, root: ET.Element) -> None:
        """Write the model-level part (offscreen multisampling) into a parsed MJCF, in place."""
        if self.multisamples is None:
            return
        visual = root.find("visual")
        if visual is None:
            visual = ET.SubElement(root, "visual")
        quality = visual.find("quality")
        if quality is None:
            quality = ET.SubElement(visual, "quality")
        quality.set("offsamples", str(self.multisamples))

    def apply_to_sim(self, sim: Any) -> None:
        """Set the scene flags of a robosuite ``MjSim``'s offscreen render context, if it has one.

        Call after every reset: robosuite creates a new context (with MuJoCo's default flags,
        shadows and reflections on) whenever it rebuilds the simulation.
        """
        context = getattr(sim, "_render_context_offscreen", None)
        if context is None:
            return
        context.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.shadows)
        context.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.reflections)
