"""One Gymnasium environment over any robosuite task.

:class:`RobosuiteTaskEnv` turns a row of :mod:`kdpe_gym.registry` (or its name) into a
``gymnasium.Env`` with real spaces, a robomimic-style observation dictionary, two action modes,
exact seeding, success reporting and error handling that never crashes the caller.

Observations (``obs_mode``)
    ``"low_dim"``: ``robot0_eef_pos`` (3), ``robot0_eef_quat`` (4, xyzw, w ≥ 0),
    ``robot0_gripper_qpos`` (2), ``object`` (robosuite's object state, every quaternion in it
    canonicalised); all float32. ``"image"``: the three robot keys plus ``{camera}_image``
    (uint8, H×W×3, upright) for each camera. ``"both"``: all of them.

Actions (``action_mode``)
    ``"abs_rot6d"`` (default, 10-D): position (3) | rotation 6D (6) | gripper (1). The target pose
    of the grip site in the world frame; rotation 6D is the first two rows of the rotation
    matrix (Diffusion Policy's convention), orthonormalised by Gram–Schmidt. Positions outside
    the task's workspace box are clipped to it. ``"delta"`` (7-D): robosuite's OSC delta
    ``[dpos, drotvec, gripper]`` in [-1, 1] (scaled by the controller to ≤ 5 cm and 0.5 rad per
    step, robot-base frame). Gripper, in both modes: -1 opens, +1 closes (robosuite's
    convention). Wrong shapes, NaN/inf and degenerate rotations raise ``ValueError``.

Episodes
    ``info["is_success"]`` on reset and on every step. Success terminates the episode when
    ``terminate_on_success`` (default True). The time limit is Gymnasium's ``TimeLimit``
    (``max_episode_steps``, set per task by the registry): truncation, never termination.
    MuJoCo instability (a NaN state, a bad-acceleration warning, an exception in the simulator)
    terminates the episode with ``info["error"]`` describing it; the observation returned is
    the last valid one.

Seeding
    ``reset(seed=s)`` reproduces the scene (object poses and sizes, robot start) and, with the
    same actions, the rollout, bit for bit. robosuite 1.5.1 draws its randomness from the global
    ``np.random`` (and ``random``); they are seeded from the env's own generator around each
    reset and restored afterwards (:mod:`kdpe_gym.seeding`), so the caller's streams are
    left as they were. ``reset()`` without a seed continues the env's generator.
"""

from __future__ import annotations

import importlib
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Any, Literal

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from kdpe_gym.contracts.actions import ABSOLUTE_ACTION_LAYOUT, OSC_ACTION_LAYOUT, arm_slices
from kdpe_gym.contracts.control import CONTROL_FREQUENCY_HZ
from kdpe_gym.contracts.observations import (
    EEF_QUAT_KEY,
    OBJECT_KEY,
    ROBOT_STATE_KEYS,
    ROBOT_STATE_SIZES,
    image_key,
)
from kdpe_gym.errors import InputError
from kdpe_gym.geometry.rotations import (
    matrix_to_quaternion,
    matrix_to_rotation_6d,
    quaternion_to_matrix,
)
from kdpe_gym.manipulation.envs.controllers import robot_controller_config
from kdpe_gym.manipulation.envs.fast_rotations import check_rotation_6d as _check_rotation_6d
from kdpe_gym.manipulation.envs.fast_rotations import (
    rotation_6d_matrix,
    unit_quaternion_on_hemisphere,
)
from kdpe_gym.manipulation.envs.perturbation import ColorShift
from kdpe_gym.registry import TaskSpec, task_spec
from kdpe_gym.rendering import RenderSettings, ensure_offscreen_rendering_possible
from kdpe_gym.seeding import scoped_global_seed

ObsMode = Literal["low_dim", "image", "both"]
ActionMode = Literal["abs_rot6d", "delta"]

_POSITION, _ROTATION, _GRIPPER = arm_slices(ABSOLUTE_ACTION_LAYOUT.arms[0])
_OSC_POSITION, _OSC_ROTATION, _OSC_GRIPPER = arm_slices(OSC_ACTION_LAYOUT.arms[0])
# The end-effector quaternion is kept on the hemisphere of a top-down gripper (a half-turn about
# x, xyzw (1, 0, 0, 0)). Its w is ≈ 0 there, so the plain w >= 0 rule would flip its sign
# back and forth during every top-down grasp.
EEF_QUAT_REFERENCE = np.array([1.0, 0.0, 0.0, 0.0])
_NEVER = 10**9  # robosuite horizon: the time limit is Gymnasium's, robosuite never ends an episode
_CONSTRUCTION_SEED = 0
_INSTABILITY_WARNINGS = [
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
]


class RobosuiteTaskEnv(gym.Env):
    """A robosuite manipulation task as a Gymnasium environment (see the module docstring).

    Args:
        task: a :class:`~kdpe_gym.registry.TaskSpec` or a task name/id known to the registry.
        obs_mode: ``"low_dim"``, ``"image"`` or ``"both"``.
        action_mode: ``"abs_rot6d"`` (10-D absolute grip-site pose) or ``"delta"`` (7-D OSC).
        cameras: image cameras (default: the task's); only used with images.
        image_size: square side, or ``(height, width)``, of camera images (default: the task's).
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns H×W×3 uint8).
        terminate_on_success: end the episode at the first success (Diffusion Policy keeps going).
        color_shift: recolour the task objects (thesis protocol, see ``ColorShift``).
        render_settings: ``"fast"`` (default: no shadows, reflections or MSAA), ``"robosuite"``
            (robosuite's own rendering) or a :class:`RenderSettings`.
        render_size: ``(height, width)`` of ``render()`` frames.
        render_camera: camera of ``render()`` frames (default: the task's).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_FREQUENCY_HZ}  # noqa: RUF012

    def __init__(
        self,
        task: TaskSpec | str = "Lift",
        *,
        obs_mode: ObsMode = "low_dim",
        action_mode: ActionMode = "abs_rot6d",
        cameras: Sequence[str] | None = None,
        image_size: int | tuple[int, int] | None = None,
        render_mode: str | None = None,
        terminate_on_success: bool = True,
        color_shift: bool = False,
        render_settings: RenderSettings | str | None = None,
        render_size: tuple[int, int] = (256, 256),
        render_camera: str | None = None,
    ) -> None:
        self.task = task if isinstance(task, TaskSpec) else task_spec(task)
        if obs_mode not in ("low_dim", "image", "both"):
            raise ValueError(f"obs_mode must be 'low_dim', 'image' or 'both', got {obs_mode!r}")
        if action_mode not in ("abs_rot6d", "delta"):
            raise ValueError(f"action_mode must be 'abs_rot6d' or 'delta', got {action_mode!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.obs_mode: ObsMode = obs_mode
        self.action_mode: ActionMode = action_mode
        self.render_mode = render_mode
        self.terminate_on_success = bool(terminate_on_success)
        self.color_shift = bool(color_shift)
        self.render_settings = RenderSettings.resolve(render_settings)
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.render_camera = render_camera or self.task.render_camera
        self.cameras = tuple(cameras) if cameras is not None else self.task.cameras
        size = self.task.image_size if image_size is None else image_size
        self.image_size = (size, size) if isinstance(size, int) else (int(size[0]), int(size[1]))
        self._use_images = obs_mode in ("image", "both")
        self._use_object = obs_mode in ("low_dim", "both")
        if self._use_images and not self.cameras:
            raise ValueError("obs_mode with images needs at least one camera in `cameras`")
        self._color_shift = ColorShift(self.task.perturbed_bodies) if self.color_shift else None
        self._workspace_low = np.asarray(self.task.workspace_low, dtype=np.float64)
        self._workspace_high = np.asarray(self.task.workspace_high, dtype=np.float64)

        self._env = self._make_robosuite_env()
        self._closed = False
        self._needs_reset = True
        self._last_obs: dict[str, np.ndarray] | None = None
        self._success_memo: bool | None = None

        raw = self._env._get_observations(force_update=True)
        self._object_keys = tuple(
            name
            for name, observable in self._env._observables.items()
            if observable.modality == "object" and name in raw
        )
        self._object_quat_keys = tuple(k for k in self._object_keys if k.endswith("quat"))
        self.observation_space = self._build_observation_space(raw)
        self.action_space = self._build_action_space()

    # ------------------------------------------------------------------ construction

    def _make_robosuite_env(self) -> Any:
        """``suite.make`` the task with our controller, cameras and XML/rendering hooks."""
        if self.task.module is not None:
            importlib.import_module(self.task.module)
        import robosuite

        controller = robot_controller_config(
            self.task.robot, "absolute" if self.action_mode == "abs_rot6d" else "delta"
        )
        height, width = self.image_size
        offscreen = self._use_images or self.render_mode == "rgb_array"
        if offscreen:
            ensure_offscreen_rendering_possible()
        kwargs: dict[str, Any] = {
            "robots": self.task.robot,
            "controller_configs": controller,
            "has_renderer": False,
            "has_offscreen_renderer": offscreen,
            "use_camera_obs": self._use_images,
            "use_object_obs": True,
            "reward_shaping": False,
            "control_freq": CONTROL_FREQUENCY_HZ,
            "horizon": _NEVER,
            "ignore_done": True,
            "hard_reset": True,
        }
        if self._use_images:
            kwargs.update(
                camera_names=list(self.cameras),
                camera_heights=height,
                camera_widths=width,
                camera_depths=False,
            )
        kwargs.update(dict(self.task.env_kwargs))
        # Construction runs robosuite's randomisation once; keep it off the caller's streams.
        with scoped_global_seed(_CONSTRUCTION_SEED):
            try:
                env = robosuite.make(self.task.robosuite_env, **kwargs)
            except ValueError as exc:
                unknown = [c for c in self.cameras if image_key(c) in str(exc)]
                if not (self._use_images and unknown):
                    raise
                raise InputError(
                    f"task {self.task.name} has no camera {unknown[0]!r} (robosuite: {exc}); "
                    f"its default cameras are {list(self.task.cameras)}"
                ) from exc
        env.set_xml_processor(self._edit_xml)
        reset_internal = env._reset_internal

        def reset_internal_then_configure_rendering() -> None:
            reset_internal()
            self.render_settings.apply_to_sim(env.sim)

        # robosuite creates a fresh render context inside _reset_internal at every hard reset and
        # renders the first observation right after; the scene flags must be set in between.
        env._reset_internal = reset_internal_then_configure_rendering
        check_success = env._check_success

        def check_success_and_remember() -> bool:
            self._success_memo = bool(check_success())
            return self._success_memo

        # robosuite's step already evaluates success (in its reward); remember that result
        # instead of running the (for ToolHang, costly) check a second time.
        env._check_success = check_success_and_remember
        return env

    def _edit_xml(self, xml: str) -> str:
        """robosuite XML processor: colour shift (optional) and model-level render settings."""
        if self._color_shift is not None:
            xml = self._color_shift.edit_xml(xml)
        root = ET.fromstring(xml)
        self.render_settings.edit_xml(root)
        return ET.tostring(root, encoding="unicode")

    def _build_observation_space(self, raw: dict[str, Any]) -> spaces.Dict:
        low_dim = {
            key: spaces.Box(
                -1.0 if key == EEF_QUAT_KEY else -np.inf,
                1.0 if key == EEF_QUAT_KEY else np.inf,
                (size,),
                np.float32,
            )
            for key, size in ROBOT_STATE_SIZES.items()
        }
        if self._use_object:
            size = sum(np.atleast_1d(raw[key]).size for key in self._object_keys)
            low_dim[OBJECT_KEY] = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        images = {
            image_key(camera): spaces.Box(0, 255, (*self.image_size, 3), np.uint8)
            for camera in (self.cameras if self._use_images else ())
        }
        return spaces.Dict({**low_dim, **images})

    def _build_action_space(self) -> spaces.Box:
        if self.action_mode == "delta":
            return spaces.Box(-1.0, 1.0, (OSC_ACTION_LAYOUT.dim,), np.float32)
        low = -np.ones(ABSOLUTE_ACTION_LAYOUT.dim)
        high = np.ones(ABSOLUTE_ACTION_LAYOUT.dim)
        low[_POSITION] = self._workspace_low
        high[_POSITION] = self._workspace_high
        return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)

    # ------------------------------------------------------------------ gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``seed`` fixes the scene exactly (see the module docstring)."""
        self._check_open()
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, 2**32))
        with scoped_global_seed(episode_seed):
            self._env.reset()
        raw = self._fresh_raw_observation()
        self._needs_reset = False
        obs = self._observation(raw)
        self._last_obs = obs
        return obs, {"is_success": self.is_success()}

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply one 20 Hz control step; see the module docstring for actions and episode ends."""
        self._check_open()
        if self._needs_reset:
            raise RuntimeError(
                "step() called before reset() or after the episode ended; call reset()"
            )
        command = self.robosuite_action(action)
        error = None
        before = self._warning_counts()
        self._success_memo = None
        try:
            raw, reward, _, _ = self._env.step(command)
            error = self._instability(before)
        except Exception as exc:  # the simulator blew up: report it, do not crash the caller
            error = f"simulation failed: {type(exc).__name__}: {exc}"
        if error is not None:
            self._needs_reset = True
            assert self._last_obs is not None
            return self._last_obs, 0.0, True, False, {"is_success": False, "error": error}
        obs = self._observation(raw)
        self._last_obs = obs
        success = self._success_memo if self._success_memo is not None else self.is_success()
        terminated = success and self.terminate_on_success
        return obs, float(reward), terminated, False, {"is_success": success}

    def render(self) -> np.ndarray | None:
        """An upright H×W×3 uint8 frame from ``render_camera`` (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            gym.logger.warn(
                "render() needs render_mode='rgb_array' at construction; returning None"
            )
            return None
        self._check_open()
        height, width = self.render_size
        frame = self._env.sim.render(width=width, height=height, camera_name=self.render_camera)
        return self._upright(frame)

    def close(self) -> None:
        """Free the simulator and its render context; safe to call more than once."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        self._env.close()

    # ------------------------------------------------------------------ conversions

    def robosuite_action(self, action: np.ndarray) -> np.ndarray:
        """Validate an action of this env and convert it to robosuite's 7-D command.

        Raises:
            ValueError: wrong shape, NaN/inf entries, or a degenerate rotation 6D.
        """
        values = np.asarray(action, dtype=np.float64)
        expected = self.action_space.shape
        if values.shape != expected:
            raise ValueError(
                f"action must have shape {expected} for action_mode={self.action_mode!r}, "
                f"got {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            bad = np.flatnonzero(~np.isfinite(values)).tolist()
            raise ValueError(f"action contains NaN or inf at indices {bad}; send finite values")
        # np.minimum/np.maximum: the same values as np.clip on finite input, at a third of its
        # dispatch cost (this runs at every step).
        if self.action_mode == "delta":
            return np.minimum(np.maximum(values, -1.0), 1.0)
        command = np.empty(OSC_ACTION_LAYOUT.dim)
        command[_OSC_POSITION] = np.minimum(
            np.maximum(values[_POSITION], self._workspace_low), self._workspace_high
        )
        rot6d = values[_ROTATION]
        _check_rotation_6d(rot6d)
        command[_OSC_ROTATION] = self._rotation_vector(rotation_6d_matrix(rot6d))
        command[_OSC_GRIPPER] = min(max(values[_GRIPPER][0], -1.0), 1.0)
        return command

    @staticmethod
    def _rotation_vector(rotation: np.ndarray) -> np.ndarray:
        """Axis-angle of a rotation matrix, through MuJoCo's C routines.

        Same result as ``kdpe_gym.geometry.rotations.matrix_to_axis_angle`` (tested), at about
        2 µs instead of ≈ 200 µs per call: this runs at every step, where the torch round trip
        would be a few percent of the simulator's own cost.
        """
        quaternion = np.empty(4)
        mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(rotation, dtype=np.float64).ravel())
        rotvec = np.empty(3)
        mujoco.mju_quat2Vel(rotvec, quaternion, 1.0)
        return rotvec

    def _observation(self, raw: dict[str, Any]) -> dict[str, np.ndarray]:
        canonical: dict[str, np.ndarray] = {
            EEF_QUAT_KEY: unit_quaternion_on_hemisphere(raw[EEF_QUAT_KEY], EEF_QUAT_REFERENCE)
        }
        if self._use_object and self._object_quat_keys:
            stacked = unit_quaternion_on_hemisphere(
                np.stack([raw[k] for k in self._object_quat_keys])
            )
            canonical.update(zip(self._object_quat_keys, stacked, strict=True))
        obs: dict[str, np.ndarray] = {
            key: np.asarray(canonical.get(key, raw[key]), dtype=np.float32)
            for key in ROBOT_STATE_KEYS
        }
        if self._use_object:
            parts = [np.atleast_1d(canonical.get(key, raw[key])) for key in self._object_keys]
            obs[OBJECT_KEY] = np.concatenate(parts).astype(np.float32)
        if self._use_images:
            for camera in self.cameras:
                obs[image_key(camera)] = self._upright(raw[image_key(camera)])
        return obs

    @staticmethod
    def _upright(image: np.ndarray) -> np.ndarray:
        """robosuite's default image convention is OpenGL's (bottom row first): flip it."""
        from robosuite import macros

        if macros.IMAGE_CONVENTION == "opengl":
            image = image[::-1]
        return np.ascontiguousarray(image, dtype=np.uint8)

    # ------------------------------------------------------------------ privileged access

    @property
    def robosuite_env(self) -> Any:
        """The wrapped robosuite environment (its ``sim`` is rebuilt at every reset)."""
        return self._env

    @property
    def sim(self) -> Any:
        """The current robosuite ``MjSim`` (``sim.model``, ``sim.data``)."""
        return self._env.sim

    def eef_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Grip-site position (3,) and rotation matrix (3, 3) in the world frame.

        This is the frame the ``abs_rot6d`` action commands.
        """
        robot = self._env.robots[0]
        site = robot.eef_site_id["right"]
        position = np.array(self.sim.data.site_xpos[site], dtype=np.float64)
        rotation = np.array(self.sim.data.site_xmat[site], dtype=np.float64).reshape(3, 3)
        return position, rotation

    def hold_action(self, gripper: float = -1.0) -> np.ndarray:
        """The ``abs_rot6d`` action that commands the current grip-site pose (float32, (10,))."""
        position, rotation = self.eef_pose()
        action = np.empty(ABSOLUTE_ACTION_LAYOUT.dim, dtype=np.float32)
        action[_POSITION] = position
        action[_ROTATION] = matrix_to_rotation_6d(rotation)
        action[_GRIPPER] = gripper
        return action

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Privileged world poses of the task objects: name -> (position (3,), rotation (3, 3))."""
        poses = {}
        for obj in self._env.model.mujoco_objects:
            body = self.sim.model.body_name2id(obj.root_body)
            position = np.array(self.sim.data.body_xpos[body], dtype=np.float64)
            rotation = np.array(self.sim.data.body_xmat[body], dtype=np.float64).reshape(3, 3)
            poses[obj.name] = (position, rotation)
        return poses

    def is_success(self) -> bool:
        """Whether the task is solved in the current simulator state."""
        return bool(self._env._check_success())

    def get_sim_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the simulator's ``qpos`` and ``qvel``."""
        return np.array(self.sim.data.qpos), np.array(self.sim.data.qvel)

    def set_sim_state(
        self, qpos: np.ndarray | None = None, qvel: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Put the simulator into a given state (after ``reset``) and return its observation.

        Used to place the scene in a configuration, e.g. a success one, without stepping.
        """
        data = self.sim.data
        for name, values, target in (("qpos", qpos, data.qpos), ("qvel", qvel, data.qvel)):
            if values is None:
                continue
            values = np.asarray(values, dtype=np.float64)
            if values.shape != target.shape:
                raise ValueError(f"{name} must have shape {target.shape}, got {values.shape}")
            target[:] = values
        self.sim.forward()
        obs = self._observation(self._fresh_raw_observation())
        self._last_obs = obs
        return obs

    def set_object_pose(
        self, name: str, position: np.ndarray, quaternion_xyzw: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Move a free task object (``object_poses()`` names) and return the new observation."""
        objects = {obj.name: obj for obj in self._env.model.mujoco_objects}
        if name not in objects:
            raise ValueError(f"unknown object {name!r}; this task has {sorted(objects)}")
        joint = objects[name].joints[0]
        qpos = np.array(self.sim.data.get_joint_qpos(joint), dtype=np.float64)
        if qpos.shape != (7,):
            raise ValueError(f"object {name!r} has no free joint, so its pose cannot be set")
        qpos[:3] = position
        if quaternion_xyzw is not None:
            rotation = quaternion_to_matrix(np.asarray(quaternion_xyzw, dtype=np.float64))
            qpos[3:] = matrix_to_quaternion(rotation, order="wxyz")
        self.sim.data.set_joint_qpos(joint, qpos)
        self.sim.forward()
        obs = self._observation(self._fresh_raw_observation())
        self._last_obs = obs
        return obs

    # ------------------------------------------------------------------ internals

    def _fresh_raw_observation(self) -> dict[str, Any]:
        """robosuite's observations of the current state, every sensor up to date.

        robosuite computes object-to-gripper sensors from the *cached* object pose of the
        previous update, so right after a reset (empty cache) they come out as zeros (a zero
        quaternion) and right after a state edit they are stale. A second forced update fixes
        both.
        """
        self._env._update_observables(force=True)
        return self._env._get_observations(force_update=True)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this environment was closed; make a new one")

    def _warning_counts(self) -> int:
        return int(self._env.sim.data._data.warning.number[_INSTABILITY_WARNINGS].sum())

    def _instability(self, before: int) -> str | None:
        data = self._env.sim.data._data
        # One sum per array: it is finite exactly when every entry is (a NaN or inf anywhere
        # makes it NaN or inf), barring a finite state so large that its sum overflows.
        if not np.isfinite(data.qpos.sum() + data.qvel.sum()):
            return "simulation unstable: NaN or inf in the state (qpos/qvel)"
        if self._warning_counts() > before:
            return "simulation unstable: MuJoCo reported a bad qpos/qvel/qacc and reset its data"
        return None
