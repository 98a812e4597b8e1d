"""Offscreen MuJoCo rendering of many small scenes through one OpenGL context.

Each scene is its own MJCF model; compiling it and uploading it to the GPU context takes
≈ 35 ms and a 224² frame ≈ 2 ms with software EGL, so one :class:`SceneRenderer` keeps a
single ``mujoco.GLContext`` for the whole generation and creates only the per-model
``MjrContext``. Shadows, reflections and multisampling are off (the fast settings of
``kdpe_gym.rendering``; this module sits below ``envs`` and so does not import it).
Nothing is simulated: ``mj_forward`` places the bodies, then the cameras render.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from types import TracebackType

import numpy as np

# MuJoCo picks its OpenGL backend when it is first imported; offscreen EGL unless told otherwise.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from kdpe_gym.retrieval.synthetic.scene import Scene, ViewSample


class SceneRenderer:
    """Render RGB images of MJCF scenes at a fixed square size. Use as a context manager."""

    def __init__(self, image_size: int) -> None:
        if image_size < 16:
            raise ValueError(f"image_size must be >= 16 pixels, got {image_size}")
        self.image_size = image_size
        self._gl = mujoco.GLContext(image_size, image_size)
        self._gl.make_current()
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()

    def render(
        self, scene: Scene, views: Sequence[ViewSample], size: int | None = None
    ) -> list[np.ndarray]:
        """One ``size``² ×3 uint8 image (upright) per view of ``scene`` (``size`` at most the
        renderer's ``image_size``, its default; the scene's MJCF must allow that size)."""
        size = self.image_size if size is None else size
        if not 16 <= size <= self.image_size:
            raise ValueError(f"size must lie in [16, {self.image_size}], got {size}")
        viewport = mujoco.MjrRect(0, 0, size, size)
        model = mujoco.MjModel.from_xml_string(scene.xml)
        data = mujoco.MjData(model)
        context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        try:
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
            mj_scene = mujoco.MjvScene(model, maxgeom=2000)
            mj_scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            mj_scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_LIGHT, "key")
            images = []
            pixels = np.empty((size, size, 3), dtype=np.uint8)
            for view in views:
                model.light_dir[key] = view.light_dir
                model.light_diffuse[key] = np.asarray(scene.light) * view.light_diffuse
                model.vis.headlight.ambient[:] = view.ambient
                mujoco.mj_forward(model, data)
                self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
                self._camera.azimuth = view.azimuth
                self._camera.elevation = view.elevation
                self._camera.distance = view.distance
                self._camera.lookat[:] = view.lookat
                mujoco.mjv_updateScene(
                    model, data, self._option, self._perturb, self._camera,
                    mujoco.mjtCatBit.mjCAT_ALL, mj_scene,
                )  # fmt: skip
                mujoco.mjr_render(viewport, mj_scene, context)
                mujoco.mjr_readPixels(pixels, None, viewport, context)
                images.append(np.flipud(pixels).copy())
            return images
        finally:
            context.free()

    def close(self) -> None:
        """Release the OpenGL context."""
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
