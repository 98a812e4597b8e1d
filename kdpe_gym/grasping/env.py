"""``kdpe_gym/GraspPartialView-v0``: a depth camera sees one object, the agent answers with one
6-DoF grasp, MuJoCo executes it (pre-grasp, approach, close, lift 15 cm, hold 5 s).

Episode
    ``reset(seed=s)`` picks (model, view) from the split by ``s`` alone
    (:func:`~kdpe_gym.grasping.splits.sample_episode`), drops the object in the view's
    orientation, lets it settle and captures the depth camera. ``reset(options={"model_index":
    i, "view_index": v})`` shows a given pair instead (it must belong to the env's split).
    ``step(grasp)`` executes the grasp and **terminates** the episode (one grasp per episode;
    there is no time limit). Reward 1.0 on success, else 0.0.
Observation (``Dict``, float32 unless noted)
    ``points`` (N, 3): the object's visible surface, world frame, resampled to exactly N
    (farthest-point sampling when more were seen, repetition when fewer, zeros when none;
    ``info["num_visible"]`` says how many were seen); ``camera_pose`` (4, 4) world-from-camera
    (OpenCV axes: x right, y down, z forward); ``camera_intrinsics`` (3, 3).
    ``obs_mode="depth"`` adds ``depth`` (H, W) metres along the optical axis (0 = no return) and
    ``mask`` (H, W) uint8 (1 = object); ``"rgbd"`` also ``rgb`` (H, W, 3) uint8 (OpenGL).
    The observation returned by ``step`` is the one of ``reset`` (the camera does not look again).
Action (10-D, float32)
    grasp centre (3; midpoint of the two pads when opened to ``width``, world, metres) |
    rotation 6D (6; the first two rows of the world-from-hand rotation, Gram–Schmidt) | opening
    width (1; metres between the pads' faces, in [0, 0.085] for the 2F-85, [0, 0.079] for the
    Panda hand). Hand frame: x approach (palm toward object), y closing axis, z = x × y
    (:mod:`~kdpe_gym.grasping.gripper`).
    ``ValueError`` on a wrong shape, NaN/inf, a degenerate rotation or a width out of range.
Info
    Always ``is_success`` and ``outcome`` ∈ {``success``, ``collision``, ``missed``,
    ``slipped``, ``unstable``} (``"none"`` before the grasp), ``lift_height``, ``hold_time``,
    ``clearance``, plus ``model_index``, ``model_name``, ``family``, ``view_index``, ``split``,
    ``num_visible``, ``table_height``, ``settle_time``, ``object_mass``, ``hand`` (the hand's
    ``hand=`` name, so that agents plan for it).
Hand
    ``hand="robotiq85"`` (default: robosuite's Robotiq 2F-85) or ``"panda"`` (robosuite's Panda
    hand), both floating on a mocap weld (:mod:`~kdpe_gym.grasping.gripper`);
    :attr:`GraspPartialViewEnv.hand` is its :class:`~kdpe_gym.grasping.gripper.Hand`.
Ground truth (privileged, on ``env.unwrapped``)
    :meth:`ground_truth_points` (n = 16384 on the complete surface, world frame),
    :meth:`object_mesh` (trimesh, world frame), :attr:`model` (object frame),
    :meth:`normalised_frame` (complete object's bounding-box centre, largest side 1),
    :attr:`view` (the whole :class:`~kdpe_gym.grasping.views.SceneView`).
Seeding
    Same seed → same object, view, cloud and outcome for the same grasp, bit for bit; the
    env never reads or seeds the global ``numpy.random`` or ``random`` streams.
Rendering
    ``render_mode="rgb_array"``: :meth:`render` gives the scene from a 3/4 view (OpenGL,
    ``MUJOCO_GL=egl`` without a display); each ``step`` then also records its execution
    (approach, close, lift, hold at 25 fps) in ``env.unwrapped.execution_frames``, ready for
    ``imageio.mimsave(path, frames, fps=env.metadata["render_fps"])``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from kdpe_gym.grasping.camera import CameraSpec, look_at_pose
from kdpe_gym.grasping.execution import OUTCOMES, GraspResult, execute_grasp
from kdpe_gym.grasping.gripper import ROBOTIQ_85, Hand, get_hand
from kdpe_gym.grasping.objects import ObjectSet, object_set
from kdpe_gym.grasping.scene import TABLE_TOP, Physics, rotation_to_quat
from kdpe_gym.grasping.splits import (
    check_split,
    sample_episode,
    split_members,
    split_of,
)
from kdpe_gym.grasping.views import NormalisedFrame, SceneCache, SceneView, prepare_view

ObsMode = Literal["points", "depth", "rgbd"]
RENDER_FPS = 25
ACTION_DIM = 10
_DEGENERATE_EPS = 1e-6
_WORKSPACE_LOW = (-0.6, -0.6, TABLE_TOP - 0.1)
_WORKSPACE_HIGH = (0.6, 0.6, TABLE_TOP + 0.6)


def decode_grasp(
    action: np.ndarray, hand: Hand = ROBOTIQ_85
) -> tuple[np.ndarray, np.ndarray, float]:
    """(centre (3,), world-from-hand rotation (3, 3), width) of a 10-D grasp; ``ValueError``
    on a wrong shape, NaN/inf, a degenerate rotation or a width outside [0, the hand's
    aperture] (0.085 m for the 2F-85)."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (ACTION_DIM,):
        raise ValueError(
            f"a grasp is a 10-D vector (centre 3 | rotation 6D 6 | width 1), got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"the grasp holds NaN or infinite values: {a.tolist()}")
    r1, r2 = a[3:6], a[6:9]
    n1 = np.linalg.norm(r1)
    scale = max(n1, float(np.linalg.norm(r2)))
    b1 = r1 / max(n1, 1e-300)
    r2o = r2 - b1 * (b1 @ r2)
    n2 = np.linalg.norm(r2o)
    if scale == 0 or n1 <= _DEGENERATE_EPS * max(scale, 1.0) or n2 <= _DEGENERATE_EPS * scale:
        raise ValueError(
            "degenerate 6D rotation: its two 3-vectors are zero or parallel; they are the first "
            "two rows of the world-from-hand rotation matrix"
        )
    rows = np.stack([b1, r2o / n2, np.cross(b1, r2o / n2)])
    width = float(a[9])
    max_width = hand.max_width
    if max_width < width <= max_width + 1e-6:  # float32 rounding of the aperture
        width = max_width
    if not 0.0 <= width <= max_width:
        raise ValueError(
            f"grasp width {width:.4f} m is outside the {hand.label}'s range [0, {max_width}] m"
        )
    return a[:3].copy(), rows, width


def encode_grasp(centre: np.ndarray, rotation: np.ndarray, width: float) -> np.ndarray:
    """The 10-D action (float32) of a grasp: centre | first two rows of ``rotation`` | width."""
    rot = np.asarray(rotation, dtype=np.float64)
    return np.concatenate(
        [np.asarray(centre, dtype=np.float64), rot[0], rot[1], [float(width)]]
    ).astype(np.float32)


class GraspPartialViewEnv(gym.Env):
    """Grasping one object from a partial view (see the module docstring).

    Args:
        split: ``"train"``, ``"holdout_views"`` or ``"holdout_models"``.
        objects: ``"procedural"``, ``"robosuite"``, a folder of meshes, or an
            :class:`~kdpe_gym.grasping.objects.ObjectSet`.
        num_points: N, the size of the observed cloud.
        obs_mode: ``"points"``, ``"depth"`` or ``"rgbd"``.
        depth_noise: standard deviation of Gaussian depth noise (metres); 0 for none.
        camera: a :class:`~kdpe_gym.grasping.camera.CameraSpec` or its fields as a dict.
        physics: a :class:`~kdpe_gym.grasping.scene.Physics` or its fields as a dict.
        pad_friction: shortcut for ``physics.pad_friction``.
        object_friction: shortcut for ``physics.object_friction``.
        hold_time: seconds the lifted object must be held (default 5).
        hand: ``"robotiq85"`` (the 2F-85, default) or ``"panda"``; anything else is an
            :class:`~kdpe_gym.errors.InputError`.
        render_mode: ``None`` or ``"rgb_array"``.
        render_size: ``(height, width)`` of rendered frames.
        scene_cache: compiled scenes kept (one per model).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}  # noqa: RUF012

    def __init__(
        self,
        split: str = "train",
        objects: str | Path | ObjectSet = "procedural",
        num_points: int = 2048,
        obs_mode: ObsMode = "points",
        depth_noise: float = 0.0,
        camera: CameraSpec | dict[str, Any] | None = None,
        physics: Physics | dict[str, Any] | None = None,
        pad_friction: float | None = None,
        object_friction: float | None = None,
        hold_time: float = 5.0,
        hand: str = "robotiq85",
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 640),
        scene_cache: int = 8,
    ) -> None:
        self.split = check_split(split)
        self.hand: Hand = get_hand(hand)
        self.objects = object_set(objects)
        if int(num_points) < 1:
            raise ValueError(f"num_points must be at least 1, got {num_points}")
        self.num_points = int(num_points)
        if obs_mode not in ("points", "depth", "rgbd"):
            raise ValueError(f"obs_mode must be 'points', 'depth' or 'rgbd', got {obs_mode!r}")
        self.obs_mode: ObsMode = obs_mode
        if not (np.isfinite(depth_noise) and depth_noise >= 0):
            raise ValueError(f"depth_noise must be a finite number >= 0, got {depth_noise}")
        self.depth_noise = float(depth_noise)
        self.camera = camera if isinstance(camera, CameraSpec) else CameraSpec(**(camera or {}))
        phys = physics if isinstance(physics, Physics) else Physics(**(physics or {}))
        if pad_friction is not None or object_friction is not None:
            phys = Physics(
                **{
                    **phys.__dict__,
                    **({"pad_friction": pad_friction} if pad_friction is not None else {}),
                    **({"object_friction": object_friction} if object_friction is not None else {}),
                }
            )
        self.physics = phys
        if hold_time <= 0:
            raise ValueError(f"hold_time must be positive, got {hold_time}")
        self.hold_time = float(hold_time)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        models, _ = split_members(self.objects, self.split)
        if not models:
            raise ValueError(
                f"split {self.split!r} of object set {self.objects.name!r} has no models "
                "(every family needs at least 4 models for one to be held out)"
            )
        self._scenes = SceneCache(self.objects, self.physics, size=scene_cache, hand=self.hand)
        self.observation_space = self._build_observation_space()
        self.action_space = spaces.Box(
            low=np.array([*_WORKSPACE_LOW, *([-1.0] * 6), 0.0], dtype=np.float32),
            high=np.array([*_WORKSPACE_HIGH, *([1.0] * 6), self.hand.max_width], dtype=np.float32),
            dtype=np.float32,
        )
        self.view: SceneView | None = None
        self.execution_frames: list[np.ndarray] = []
        self.last_result: GraspResult | None = None
        self._obs: dict[str, np.ndarray] | None = None
        self._info: dict[str, Any] = {}
        self._episode_seed = 0
        self._done = True
        self._renderers: dict[int, mujoco.Renderer] = {}

    # ------------------------------------------------------------------ spaces

    def _build_observation_space(self) -> spaces.Dict:
        n, h, w = self.num_points, self.camera.height, self.camera.width
        inf = np.float32(np.inf)
        keys: dict[str, spaces.Space] = {
            "points": spaces.Box(-inf, inf, (n, 3), np.float32),
            "camera_pose": spaces.Box(-inf, inf, (4, 4), np.float32),
            "camera_intrinsics": spaces.Box(-inf, inf, (3, 3), np.float32),
        }
        if self.obs_mode in ("depth", "rgbd"):
            keys["depth"] = spaces.Box(0.0, inf, (h, w), np.float32)
            keys["mask"] = spaces.Box(0, 1, (h, w), np.uint8)
        if self.obs_mode == "rgbd":
            keys["rgb"] = spaces.Box(0, 255, (h, w, 3), np.uint8)
        return spaces.Dict(keys)

    # ------------------------------------------------------------------ episode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Show the (model, view) of ``seed`` (or of ``options``), settled and captured."""
        super().reset(seed=seed)
        options = dict(options or {})
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
        if "model_index" in options or "view_index" in options:
            model_index, view_index = int(options["model_index"]), int(options["view_index"])
            actual = split_of(self.objects, model_index, view_index)
            if actual != self.split:
                raise ValueError(
                    f"(model {model_index}, view {view_index}) belongs to split {actual!r}, not "
                    f"to this env's {self.split!r}; make the env with split={actual!r}"
                )
        else:
            model_index, view_index = sample_episode(self.objects, self.split, episode_seed)
        self._episode_seed = episode_seed
        noise_rng = np.random.default_rng((episode_seed, 1)) if self.depth_noise > 0 else None
        scene = self._scenes.get(model_index)
        self.view = prepare_view(
            scene,
            self.objects,
            model_index,
            view_index,
            camera=self.camera,
            depth_noise=self.depth_noise,
            rng=noise_rng,
            full_image=self.obs_mode != "points",
        )
        self._obs = self._observation()
        info = self.objects.model_info(model_index)
        self._info = {
            "model_index": int(model_index),
            "model_name": info.name,
            "family": info.family,
            "view_index": int(view_index),
            "split": self.split,
            "num_visible": self.view.num_visible,
            "table_height": TABLE_TOP,
            "settle_time": float(scene.settle_time),
            "object_mass": float(scene.object_mass),
            "episode_seed": episode_seed,
            "hand": self.hand.name,
        }
        self.execution_frames = []
        self.last_result = None
        self._done = False
        return self._copy_obs(), {**self._info, **self._no_outcome()}

    @staticmethod
    def _no_outcome() -> dict[str, Any]:
        return {
            "is_success": False,
            "outcome": "none",
            "lift_height": 0.0,
            "hold_time": 0.0,
            "clearance": 0.0,
        }

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Execute the grasp; the episode terminates (see the module docstring)."""
        if self.view is None or self._done:
            raise RuntimeError("call reset() before step(): an episode is one grasp")
        centre, rotation, width = decode_grasp(action, self.hand)
        self.execution_frames = []
        hook = self._record_frame if self.render_mode == "rgb_array" else None
        try:
            result = execute_grasp(
                self.view.scene,
                centre,
                rotation,
                width,
                frame_hook=hook,
                frame_every=1.0 / RENDER_FPS,
                hold_time=self.hold_time,
            )
        except mujoco.FatalError as err:  # pragma: no cover - MuJoCo aborts are rare
            result = GraspResult("unstable", detail=f"MuJoCo error: {err}")
        self.last_result = result
        self._done = True
        info = {
            **self._info,
            "is_success": result.is_success,
            "outcome": result.outcome,
            "lift_height": float(result.lift_height),
            "hold_time": float(result.hold_time),
            "clearance": float(result.clearance),
            "closed_angle": float(result.closed_angle),
            "detail": result.detail,
        }
        assert result.outcome in OUTCOMES
        return self._copy_obs(), float(result.is_success), True, False, info

    # ------------------------------------------------------------------ observation

    def _observation(self) -> dict[str, np.ndarray]:
        view = self.view
        obs = {
            "points": view.points(self.num_points),
            "camera_pose": view.camera_pose.astype(np.float32),
            "camera_intrinsics": view.camera_intrinsics.astype(np.float32),
        }
        if self.obs_mode in ("depth", "rgbd"):
            obs["depth"] = view.depth.depth.astype(np.float32)
            obs["mask"] = view.depth.mask.astype(np.uint8)
        if self.obs_mode == "rgbd":
            obs["rgb"] = self._render_camera_rgb()
        return obs

    def _copy_obs(self) -> dict[str, np.ndarray]:
        return {k: v.copy() for k, v in self._obs.items()}

    # ------------------------------------------------------------------ ground truth

    def ground_truth_points(
        self, n: int = 16384, seed: int | None = None, with_normals: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """``n`` points on the complete object's surface at its settled pose (world frame).

        ``seed`` defaults to the episode's seed, so the same episode gives the same points."""
        self._check_reset()
        seed = self._episode_seed if seed is None else int(seed)
        return self.view.ground_truth_points(n, seed=seed, with_normals=with_normals)

    def object_mesh(self):
        """The model's mesh at its settled pose (``trimesh.Trimesh``, world frame)."""
        self._check_reset()
        return self.view.object_mesh()

    @property
    def model(self):
        """The episode's :class:`~kdpe_gym.grasping.objects.ObjectModel` (object frame)."""
        self._check_reset()
        return self.view.model

    def normalised_frame(self) -> NormalisedFrame:
        """The thesis' normalised frame of the complete object (see :class:`NormalisedFrame`)."""
        self._check_reset()
        return self.view.normalised_frame()

    def _check_reset(self) -> None:
        if self.view is None:
            raise RuntimeError("call reset() first: there is no object yet")

    # ------------------------------------------------------------------ rendering

    def _renderer(self, height: int, width: int) -> mujoco.Renderer:
        from kdpe_gym.rendering import ensure_offscreen_rendering_possible

        ensure_offscreen_rendering_possible()
        model = self.view.scene.model
        key = (id(model), height, width)
        renderer = self._renderers.get(key)
        if renderer is None:
            for old in self._renderers.values():
                old.close()
            self._renderers = {}
            renderer = mujoco.Renderer(model, height, width)
            self._renderers[key] = renderer
        return renderer

    def _aim_camera(self, name: str, pose: np.ndarray, fovy: float) -> None:
        model = self.view.scene.model
        cam = model.camera(name).id
        model.cam_pos[cam] = pose[:3, 3]
        # MuJoCo cameras look along -z with y up; OpenCV's look along +z with y down
        model.cam_quat[cam] = rotation_to_quat(pose[:3, :3] @ np.diag([1.0, -1.0, -1.0]))
        model.cam_fovy[cam] = fovy
        # the renderer reads the camera's pose from the data, which the last forward pass
        # computed from the old model pose: update the cameras (no effect on the physics)
        mujoco.mj_camlight(model, self.view.scene.data)

    def _render_camera_rgb(self) -> np.ndarray:
        self._aim_camera("depth_camera", self.view.camera_pose, self.camera.fov_y())
        renderer = self._renderer(self.camera.height, self.camera.width)
        renderer.update_scene(self.view.scene.data, camera="depth_camera")
        return renderer.render().copy()

    def _render_frame(self) -> np.ndarray:
        view = self.view
        target = view.scene.settled_position + np.array([0.0, 0.0, 0.08])
        spec = CameraSpec(
            width=self.render_size[1], height=self.render_size[0], fov_x=60.0,
            distance=0.6, elevation=25.0, azimuth=-35.0,
        )  # fmt: skip
        self._aim_camera("render_camera", look_at_pose(spec, target), spec.fov_y())
        renderer = self._renderer(*self.render_size)
        renderer.update_scene(view.scene.data, camera="render_camera")
        return renderer.render().copy()

    def _record_frame(self, phase: str) -> None:
        del phase
        self.execution_frames.append(self._render_frame())

    def render(self) -> np.ndarray | None:
        """The scene now, H×W×3 uint8, from a 3/4 view (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            gym.logger.warn(
                "render() needs render_mode='rgb_array' at construction; returning None"
            )
            return None
        if self.view is None:
            return np.zeros((*self.render_size, 3), dtype=np.uint8)
        return self._render_frame()

    def close(self) -> None:
        """Free the render contexts; safe to call more than once."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers = {}
