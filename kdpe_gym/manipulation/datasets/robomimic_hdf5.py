"""robomimic HDF5 files <-> LeRobot datasets.

robomimic's layout::

    data                      attrs: env_args (JSON), total (frames)
      demo_N                  attrs: num_samples
        obs/<key>             robot0_eef_pos, robot0_eef_quat, robot0_gripper_qpos, object,
                              <camera>_image (uint8 H×W×3) ...
        next_obs/<key>        (optional)
        actions               (T, 7): OSC delta [dpos, drotvec, gripper] in [-1, 1]
        actions_abs           (T, 7), optional: absolute [pos, rotvec, gripper]
        states                (T, S): MuJoCo flattened states (time, qpos, qvel)
        rewards, dones        (T,)
    mask/<filter>             demo names (bytes) of each filter key (train, valid, better ...)

Conversion to LeRobot (:func:`convert_robomimic`) makes the 10-D absolute action
(position | rotation 6D | gripper, world frame, the ``abs_rot6d`` mode of the ``kdpe_gym``
environments). ``actions_abs`` is used when present; otherwise, for delta actions, every stored
state is put into a robosuite simulator built from ``env_args`` and the delta action is handed to
the arm's OSC controller, whose goal pose is the absolute action - what robomimic's
``robosuite_add_absolute_actions`` / Diffusion Policy's ``RobomimicAbsoluteActionConverter`` do.
Controller configurations of robosuite 1.5 (``{"type": "BASIC", "body_parts": ...}``) and of
older releases (``{"type": "OSC_POSE", "control_delta": true, ...}``) are both understood.
Filter keys become episode filters; the original delta actions and states are kept.

Export (:func:`export_robomimic`) writes a dataset back in the same layout, with ``actions``
(the original deltas when the dataset came from robomimic, else the absolute 7-D actions),
``actions_abs``, ``states``, ``obs``/``next_obs``, rewards, dones and masks.
"""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kdpe_gym.contracts.actions import ABSOLUTE_ACTION_LAYOUT, OSC_ACTION_LAYOUT, arm_slices
from kdpe_gym.contracts.control import CONTROL_FREQUENCY_HZ
from kdpe_gym.contracts.observations import (
    OBJECT_KEY,
    ROBOT_STATE_KEYS,
    camera_of,
    image_key,
    split_robot_state,
)
from kdpe_gym.errors import MissingInputError
from kdpe_gym.geometry.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rotation_6d,
    rotation_6d_to_matrix,
)
from kdpe_gym.manipulation.datasets.lerobot_io import (
    LEROBOT_PARTS,
    DatasetError,
    Episode,
    EpisodeInfo,
    OutputExistsError,
    load_episodes,
    read_marker,
    write_dataset,
)
from kdpe_gym.manipulation.envs.controllers import robot_controller_config

TIER_MASKS: tuple[str, ...] = ("better", "okay", "worse")
_ABS_POS, _ABS_ROT, _ABS_GRIP = arm_slices(ABSOLUTE_ACTION_LAYOUT.arms[0])
_OSC_POS, _OSC_ROT, _OSC_GRIP = arm_slices(OSC_ACTION_LAYOUT.arms[0])
_DEMO = re.compile(r"^demo_(\d+)$")


# ---------------------------------------------------------------------------- controllers


@dataclass(frozen=True)
class ControllerSpec:
    """What a robomimic ``env_args`` says about the arm controller."""

    composite: dict[str, Any]
    """robosuite 1.5 composite controller config (converted from an old part config)."""
    delta: bool
    """Whether ``actions`` are deltas (True) or absolute poses."""
    ref_frame: str
    """``"base"`` or ``"world"``: the frame the controller reads its input in."""


def controller_spec(env_args: Mapping[str, Any]) -> ControllerSpec:
    """Parse ``env_args["env_kwargs"]["controller_configs"]`` (robosuite 1.5 or older)."""
    from robosuite.controllers.composite.composite_controller_factory import (
        refactor_composite_controller_config,
    )

    kwargs = env_args.get("env_kwargs", {})
    config = kwargs.get("controller_configs")
    if not isinstance(config, Mapping) or "type" not in config:
        raise DatasetError(
            "env_args.env_kwargs.controller_configs is missing or has no 'type'; the file's "
            "env_args must name its controller (robosuite 1.5 BASIC or an old OSC_POSE config)"
        )
    robots = kwargs.get("robots", ["Panda"])
    robot = robots[0] if isinstance(robots, list | tuple) else robots
    config = copy.deepcopy(dict(config))
    if "body_parts" not in config:
        if config["type"] not in ("OSC_POSE", "OSC_POSITION"):
            raise DatasetError(
                f"controller type {config['type']!r} is not an operational-space controller; "
                "only OSC_POSE (old robosuite) or BASIC with an OSC_POSE arm can be converted"
            )
        delta = bool(config.get("control_delta", True))
        config["input_type"] = "delta" if delta else "absolute"
        composite = refactor_composite_controller_config(config, robot, ["right"])
    else:
        composite = config
        arm = composite["body_parts"].get("right")
        if arm is None:
            raise DatasetError("controller_configs.body_parts has no 'right' arm to convert")
        delta = arm.get("input_type", "delta") == "delta"
    ref_frame = composite["body_parts"]["right"].get("input_ref_frame", "base")
    return ControllerSpec(composite=composite, delta=delta, ref_frame=ref_frame)


class AbsoluteActionReplayer:
    """Turns delta OSC actions into absolute 10-D actions by replaying the stored states.

    For each frame the simulator is set to ``states[t]``, the arm controller is updated and
    given the delta action, and its goal pose (converted from the controller's frame to the
    world frame) is the absolute action. This is exact: robosuite sets the goal from that same
    state at the first substep of the original step.
    """

    def __init__(self, env_args: Mapping[str, Any]) -> None:
        import robosuite

        from kdpe_gym.seeding import scoped_global_seed

        spec = controller_spec(env_args)
        if not spec.delta:
            raise DatasetError("this file's actions are already absolute; nothing to replay")
        kwargs = dict(env_args.get("env_kwargs", {}))
        kwargs.update(
            controller_configs=spec.composite,
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            ignore_done=True,
        )
        for key in (
            "camera_names",
            "camera_heights",
            "camera_widths",
            "camera_depths",
            "render_gpu_device_id",
            "camera_segmentations",
        ):
            kwargs.pop(key, None)
        env_name = env_args.get("env_name")
        if not env_name:
            raise DatasetError("env_args has no env_name; it must name the robosuite task")
        # robosuite 1.5.1 draws its randomisation from the global stream: keep it scoped.
        with scoped_global_seed(0):
            try:
                self.env = robosuite.make(env_name, **kwargs)
            except TypeError as exc:
                raise DatasetError(
                    f"env_args.env_kwargs do not fit robosuite.make({env_name!r}): {exc}"
                ) from exc
            self.env.reset()
        self.spec = spec

    def state_dim(self) -> int:
        """Length of a flattened state of this simulator."""
        return int(self.env.sim.get_state().flatten().shape[0])

    def convert(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Absolute 10-D actions (T, 10) for ``actions`` (T, 7) taken in ``states`` (T, S)."""
        sim = self.env.sim
        if states.shape[1] != self.state_dim():
            raise DatasetError(
                f"states have {states.shape[1]} dimensions but this robosuite model has "
                f"{self.state_dim()}; the file was recorded with another model or release"
            )
        robot = self.env.robots[0]
        arm = robot.part_controllers["right"]
        arm.set_goal_update_mode("achieved")
        out = np.empty((len(actions), ABSOLUTE_ACTION_LAYOUT.dim), dtype=np.float64)
        for t, (state, action) in enumerate(zip(states, actions, strict=True)):
            sim.set_state_from_flattened(state)
            sim.forward()
            robot.composite_controller.update_state()
            arm.update(force=True)
            arm.goal_pos = None
            arm.goal_ori = None
            arm.set_goal(np.asarray(action[_OSC_POS.start : _OSC_ROT.stop], dtype=np.float64))
            pos, ori = np.array(arm.goal_pos), np.array(arm.goal_ori)
            if self.spec.ref_frame == "base":
                pos = arm.origin_pos + arm.origin_ori @ pos
                ori = arm.origin_ori @ ori
            out[t, _ABS_POS] = pos
            out[t, _ABS_ROT] = matrix_to_rotation_6d(ori)
            out[t, _ABS_GRIP] = action[_OSC_GRIP]
        return out

    def close(self) -> None:
        """Free the simulator."""
        self.env.close()


def absolute_7d_to_10d(actions: np.ndarray) -> np.ndarray:
    """[pos, rotvec, gripper] (T, 7) -> [pos, rot6d, gripper] (T, 10)."""
    rot = axis_angle_to_matrix(np.asarray(actions[:, _OSC_ROT], dtype=np.float64))
    parts = [actions[:, _OSC_POS], matrix_to_rotation_6d(rot), actions[:, _OSC_GRIP]]
    return np.concatenate(parts, axis=1)


def absolute_10d_to_7d(actions: np.ndarray) -> np.ndarray:
    """[pos, rot6d, gripper] (T, 10) -> [pos, rotvec, gripper] (T, 7)."""
    rot = rotation_6d_to_matrix(np.asarray(actions[:, _ABS_ROT], dtype=np.float64))
    parts = [actions[:, _ABS_POS], matrix_to_axis_angle(rot), actions[:, _ABS_GRIP]]
    return np.concatenate(parts, axis=1)


# ---------------------------------------------------------------------------- reading


def _demo_names(data: Any) -> list[str]:
    names = [k for k in data if _DEMO.match(k)]
    return sorted(names, key=lambda n: int(_DEMO.match(n).group(1)))  # type: ignore[union-attr]


@contextmanager
def open_hdf5(path: Path) -> Iterator[Any]:
    """``h5py.File(path, "r")``, with a missing or unreadable file reported as bad input.

    h5py answers a file that is not HDF5 (truncated, corrupt, another format) with a bare
    ``OSError``; this names the file and what to do instead.
    """
    import h5py

    if not path.is_file():
        raise MissingInputError(f"{path} does not exist; pass a robomimic HDF5 file")
    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(
            f"{path} is not a readable HDF5 file ({exc}); the file is corrupt, truncated or of "
            "another format - pass a robomimic .hdf5 file"
        ) from None
    with handle as f:
        yield f


def read_env_args(path: str | Path) -> dict[str, Any]:
    """The ``env_args`` of a robomimic file (raises when the file lacks them)."""
    with open_hdf5(Path(path)) as f:
        return _env_args(f, Path(path))


def _env_args(f: Any, path: Path) -> dict[str, Any]:
    if "data" not in f:
        raise DatasetError(f"{path} has no 'data' group; it is not a robomimic HDF5 file")
    raw = f["data"].attrs.get("env_args")
    if raw is None:
        raise DatasetError(f"{path}: data has no 'env_args' attribute (robomimic writes one)")
    return json.loads(raw)


def _masks(f: Any) -> dict[str, set[str]]:
    if "mask" not in f:
        return {}
    return {
        name: {v.decode() if isinstance(v, bytes) else str(v) for v in f["mask"][name][()]}
        for name in f["mask"]
    }


def _check_demo(path: Path, name: str, demo: Any) -> None:
    required = ["actions", "states", *[f"obs/{k}" for k in (*ROBOT_STATE_KEYS, OBJECT_KEY)]]
    missing = [k for k in required if k not in demo]
    if missing:
        raise DatasetError(
            f"{path}: data/{name} lacks {missing}; robomimic low-dim keys "
            f"{[*ROBOT_STATE_KEYS, OBJECT_KEY]}, 'actions' and 'states' are required"
        )
    actions = demo["actions"]
    if actions.ndim != 2 or actions.shape[1] != OSC_ACTION_LAYOUT.dim:
        raise DatasetError(
            f"{path}: data/{name}/actions has shape {actions.shape}; a single-arm OSC_POSE "
            "action is 7-D (dpos, drotvec, gripper)"
        )
    if "actions_abs" in demo and demo["actions_abs"].shape != actions.shape:
        raise DatasetError(
            f"{path}: data/{name}/actions_abs has shape {demo['actions_abs'].shape}, expected "
            f"{actions.shape}"
        )
    t = actions.shape[0]
    for key in ("states", *[f"obs/{k}" for k in demo["obs"]]):
        if demo[key].shape[0] != t:
            raise DatasetError(
                f"{path}: data/{name}/{key} has {demo[key].shape[0]} frames, actions have {t}"
            )


def _task_name(env_name: str) -> str:
    from kdpe_gym.registry import task_spec

    try:
        return task_spec(env_name).name
    except ValueError:
        return env_name


def _robomimic_episodes(
    path: Path, filters: Sequence[str] | None, profile: str, progress: bool
) -> Iterator[Episode]:
    from tqdm import tqdm

    from kdpe_gym.registry import instruction_for

    with open_hdf5(path) as f:
        env_args = _env_args(f, path)
        spec = controller_spec(env_args)
        masks = _masks(f)
        names = _demo_names(f["data"])
        if filters:
            unknown = [m for m in filters if m not in masks]
            if unknown:
                raise DatasetError(
                    f"{path}: unknown filter(s) {unknown}; the file has {sorted(masks)}"
                )
            names = [n for n in names if all(n in masks[m] for m in filters)]
        if not names:
            raise DatasetError(f"{path}: no demos to convert")
        for name in names:
            _check_demo(path, name, f["data"][name])
        replayer = None
        task = instruction_for(
            _task_name(env_args.get("env_name", "")) or str(env_args.get("env_name", ""))
        )
        try:
            for name in tqdm(names, desc="convert", unit="demo", disable=not progress):
                demo = f["data"][name]
                obs = demo["obs"]
                actions = np.asarray(demo["actions"][()], dtype=np.float64)
                states = np.asarray(demo["states"][()], dtype=np.float64)
                if "actions_abs" in demo:
                    absolute = absolute_7d_to_10d(np.asarray(demo["actions_abs"][()]))
                elif spec.delta:
                    if replayer is None:
                        replayer = AbsoluteActionReplayer(env_args)
                    absolute = replayer.convert(states, actions)
                else:
                    absolute = absolute_7d_to_10d(actions)
                member = sorted(m for m, demos in masks.items() if name in demos)
                tiers = [m for m in member if m in TIER_MASKS]
                operators = [m for m in member if "operator" in m]
                t = actions.shape[0]
                yield Episode(
                    task=task,
                    state=np.concatenate([obs[k][()] for k in ROBOT_STATE_KEYS], axis=1),
                    environment_state=np.asarray(obs[OBJECT_KEY][()]),
                    action=absolute.astype(np.float32),
                    reward=np.asarray(demo["rewards"][()] if "rewards" in demo else np.zeros(t)),
                    done=np.asarray(
                        demo["dones"][()] if "dones" in demo else np.arange(t) == t - 1, dtype=bool
                    ),
                    info=EpisodeInfo(
                        profile=profile,
                        operator=operators[0] if operators else f"{profile}_operator",
                        skill_tier=tiers[0]
                        if tiers
                        else ("proficient" if profile == "ph" else "unknown"),
                        seed=-1,
                        filters=tuple(member),
                    ),
                    images={
                        camera_of(k): np.asarray(obs[k][()], dtype=np.uint8)
                        for k in obs
                        if camera_of(k) is not None
                    },
                    sim_state=states,
                    delta_action=actions if spec.delta else None,
                )
        finally:
            if replayer is not None:
                replayer.close()


def convert_robomimic(
    path: str | Path,
    out: str | Path,
    *,
    overwrite: bool = False,
    profile: str | None = None,
    filters: Sequence[str] | None = None,
    progress: bool = True,
) -> Path:
    """Convert a robomimic HDF5 file into a LeRobot dataset at ``out`` (see the module doc).

    ``profile`` defaults to ``"mh"`` when the file has better/okay/worse masks, else ``"ph"``;
    ``filters`` keeps only demos in every named mask. The whole file is checked before anything
    is written; on any error no dataset is left at ``out``.
    """
    path, out = Path(path), Path(out)
    # A missing, corrupt or foreign input fails here, before --overwrite deletes anything.
    with open_hdf5(path) as f:
        env_args = _env_args(f, path)
        masks = _masks(f)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {out} is a file; pass a folder for the dataset")
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise OutputExistsError(f"{out} exists and is not empty; pass --overwrite to replace")
        shutil.rmtree(out)
    if profile is None:
        profile = "mh" if any(m in masks for m in TIER_MASKS) else "ph"
    spec = controller_spec(env_args)
    try:
        write_dataset(
            _robomimic_episodes(path, filters, profile, progress),
            out,
            repo_id=f"kdpe_gym/{path.stem}",
            extra={
                "source": "robomimic",
                "source_file": path.name,
                "env_args": env_args,
                "delta_actions": spec.delta,
                "masks": sorted(masks),
            },
        )
    except BaseException:
        if out.exists() and not any(p for p in out.iterdir() if p.name not in LEROBOT_PARTS):
            shutil.rmtree(out, ignore_errors=True)
        raise
    return out


# ---------------------------------------------------------------------------- writing


def absolute_env_args(task: str) -> dict[str, Any]:
    """robomimic ``env_args`` for the ``kdpe_gym`` abs_rot6d controller (robosuite 1.5)."""
    from kdpe_gym.registry import task_spec

    spec = task_spec(task)
    controller = robot_controller_config(spec.robot, "absolute")
    return {
        "env_name": spec.robosuite_env,
        "env_version": "1.5.1",
        "type": 1,
        "env_kwargs": {
            "robots": [spec.robot],
            "controller_configs": controller,
            "control_freq": CONTROL_FREQUENCY_HZ,
            "reward_shaping": False,
            "use_object_obs": True,
            "ignore_done": True,
            "has_renderer": False,
            "has_offscreen_renderer": False,
            "use_camera_obs": False,
        },
    }


def write_robomimic(
    episodes: Sequence[Episode],
    out: str | Path,
    env_args: Mapping[str, Any],
    *,
    object_dim: int | None = None,
) -> Path:
    """Write episodes in robomimic's HDF5 layout (atomically: temporary file, then rename)."""
    import h5py

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    masks: dict[str, list[str]] = {}
    try:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            total = 0
            for i, ep in enumerate(episodes):
                name = f"demo_{i}"
                g = data.create_group(name)
                obs = {**split_robot_state(ep.state), OBJECT_KEY: ep.environment_state}
                for cam, frames in ep.images.items():
                    obs[image_key(cam)] = frames
                og, ng = g.create_group("obs"), g.create_group("next_obs")
                for key, values in obs.items():
                    og.create_dataset(key, data=values)
                    ng.create_dataset(key, data=np.concatenate([values[1:], values[-1:]]))
                absolute = absolute_10d_to_7d(ep.action.astype(np.float64))
                g.create_dataset(
                    "actions",
                    data=absolute if ep.delta_action is None else ep.delta_action,
                )
                g.create_dataset("actions_abs", data=absolute)
                if ep.sim_state is not None:
                    g.create_dataset("states", data=ep.sim_state)
                g.create_dataset("rewards", data=ep.reward)
                g.create_dataset("dones", data=ep.done.astype(np.int64))
                g.attrs["num_samples"] = len(ep)
                total += len(ep)
                keys = set(ep.info.filters)
                if ep.info.skill_tier in TIER_MASKS:
                    keys.add(ep.info.skill_tier)
                for key in keys:
                    masks.setdefault(key, []).append(name)
            data.attrs["total"] = total
            data.attrs["env_args"] = json.dumps(env_args)
            if masks:
                mg = f.create_group("mask")
                for key, names in sorted(masks.items()):
                    mg.create_dataset(key, data=np.array(names, dtype="S"))
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def export_robomimic(root: str | Path, out: str | Path, *, overwrite: bool = False) -> Path:
    """Export the kdpe-gym dataset at ``root`` to a robomimic HDF5 file ``out``.

    ``env_args`` are the original file's for a converted dataset, else those of the
    ``kdpe_gym`` absolute controller for the collection's task.
    """
    out = Path(out)
    if out.exists() and not overwrite:
        raise OutputExistsError(f"{out} exists; pass --overwrite to replace it")
    marker = read_marker(root)
    if "env_args" in marker:
        env_args = marker["env_args"]
    elif "collection" in marker:
        env_args = absolute_env_args(marker["collection"]["task"])
    else:
        raise DatasetError(f"{root}: the dataset records neither env_args nor its task")
    return write_robomimic(load_episodes(root), out, env_args)
