"""The one table of kdpe-gym environments and their registration with Gymnasium.

Each row of :data:`TASKS` is one robosuite task; it yields two Gymnasium ids in the ``kdpe_gym``
namespace, the task itself and its colour-perturbed twin (``kdpe_gym/Lift-v0``,
``kdpe_gym/Lift-ColorShift-v0``). To add a task, append one :class:`TaskSpec` row; if its
robosuite class is defined in this package (``kdpe_gym.envs.tasks``), name that module in
``module`` so it is imported (and the class registered with robosuite) before the environment is
made. Registration stores only strings, so ``import kdpe_gym`` does not import robosuite.
"""

from __future__ import annotations

from dataclasses import dataclass, field

NAMESPACE = "kdpe_gym"
ENTRY_POINT = "kdpe_gym.envs.robosuite_env:RobosuiteTaskEnv"


@dataclass(frozen=True)
class TaskSpec:
    """One robosuite task and its evaluation defaults.

    Attributes:
        name: short task name; the ids are ``kdpe_gym/{name}-v0`` and
            ``kdpe_gym/{name}-ColorShift-v0``.
        robosuite_env: the name robosuite's registry knows the task class by (``suite.make``).
        horizon: default ``max_episode_steps`` (the robomimic / KDPE evaluation horizon).
        mh_collection_horizon: the time limit for collecting ``mh`` demonstrations, or None for
            ``horizon + 100`` (RoboMimic's rule: 400 for ph, 500 for mh).
        perturbed_objects: human-readable names of the objects the colour shift recolours.
        perturbed_bodies: MJCF body-name prefixes of those objects (see ``ColorShift``).
        cameras: default image cameras (observation keys ``{camera}_image``).
        image_size: default square image side in pixels.
        workspace_low: lower corner (world frame, metres) of the box absolute positions are
            clipped to.
        workspace_high: upper corner of that box.
        render_camera: the camera ``render()`` uses for videos.
        robot: robosuite robot name.
        module: a module to import before ``suite.make`` (it defines the task class), or None.
        env_kwargs: extra keyword arguments for ``suite.make``, as ``(name, value)`` pairs.
    """

    name: str
    robosuite_env: str
    horizon: int
    perturbed_objects: tuple[str, ...]
    perturbed_bodies: tuple[str, ...]
    mh_collection_horizon: int | None = None
    cameras: tuple[str, ...] = ("agentview", "robot0_eye_in_hand")
    image_size: int = 84
    workspace_low: tuple[float, float, float] = (-0.35, -0.40, 0.80)
    workspace_high: tuple[float, float, float] = (0.35, 0.40, 1.35)
    render_camera: str = "agentview"
    robot: str = "Panda"
    module: str | None = None
    env_kwargs: tuple[tuple[str, object], ...] = field(default=())

    def env_id(self, color_shift: bool = False) -> str:
        """The Gymnasium id of this task (or of its colour-perturbed twin)."""
        suffix = "-ColorShift-v0" if color_shift else "-v0"
        return f"{NAMESPACE}/{self.name}{suffix}"


TASKS: tuple[TaskSpec, ...] = (
    TaskSpec(
        name="Lift",
        robosuite_env="Lift",
        horizon=400,
        perturbed_objects=("cube",),
        perturbed_bodies=("cube_",),
    ),
    TaskSpec(
        name="Can",
        robosuite_env="PickPlaceCan",
        horizon=400,
        perturbed_objects=("can",),
        perturbed_bodies=("Can_",),
        workspace_low=(-0.30, -0.55, 0.80),
        workspace_high=(0.40, 0.55, 1.35),
    ),
    TaskSpec(
        name="Square",
        robosuite_env="NutAssemblySquare",
        horizon=400,
        perturbed_objects=("square nut",),
        perturbed_bodies=("SquareNut_",),
        workspace_low=(-0.35, -0.40, 0.82),
    ),
    TaskSpec(
        name="ToolHang",
        robosuite_env="ToolHang",
        horizon=700,
        perturbed_objects=("frame", "tool"),
        # RoboMimic has no ToolHang mh. The ph expert takes ~620 of its 700 steps, and the
        # slowest mh tier moves at half its speed with pauses: they need up to twice as long.
        mh_collection_horizon=1400,
        perturbed_bodies=("frame_", "tool_"),
        cameras=("sideview", "robot0_eye_in_hand"),
        image_size=240,
        workspace_high=(0.35, 0.40, 1.50),
        render_camera="sideview",
    ),
    TaskSpec(
        name="Coffee",
        robosuite_env="Coffee",
        horizon=700,
        perturbed_objects=("coffee pod",),
        perturbed_bodies=("coffee_pod_",),
        module="kdpe_gym.envs.tasks",
    ),
    TaskSpec(
        name="StackThree",
        robosuite_env="StackThree",
        horizon=700,
        perturbed_objects=("cube A", "cube B", "cube C"),
        perturbed_bodies=("cubeA_", "cubeB_", "cubeC_"),
        module="kdpe_gym.envs.tasks",
    ),
    TaskSpec(
        name="ThreePieceAssembly",
        robosuite_env="ThreePieceAssembly",
        horizon=700,
        perturbed_objects=("base", "piece 1", "piece 2"),
        perturbed_bodies=("base_", "piece_1_", "piece_2_"),
        module="kdpe_gym.envs.tasks",
    ),
    TaskSpec(
        name="Stack",
        robosuite_env="Stack",
        horizon=400,
        perturbed_objects=("cube A", "cube B"),
        perturbed_bodies=("cubeA_", "cubeB_"),
    ),
)
"""Every task; append a row to add one (MimicGen rows name ``module="kdpe_gym.envs.tasks"``)."""


def task_spec(task: str) -> TaskSpec:
    """Find a row by task name (``"Lift"``), robosuite name (``"PickPlaceCan"``) or env id."""
    for spec in TASKS:
        if task in (spec.name, spec.robosuite_env, spec.env_id(False), spec.env_id(True)):
            return spec
    known = ", ".join(spec.name for spec in TASKS)
    raise ValueError(
        f"unknown task {task!r}; known tasks: {known} (or add a row to kdpe_gym.registry.TASKS)"
    )


def register_envs() -> None:
    """Register both ids of every row with Gymnasium; calling it again registers nothing twice.

    Cheap: only strings are stored, robosuite is imported when an environment is made.
    """
    from gymnasium.envs.registration import register, registry

    for spec in TASKS:
        for color_shift in (False, True):
            env_id = spec.env_id(color_shift)
            if env_id in registry:
                continue
            register(
                id=env_id,
                entry_point=ENTRY_POINT,
                max_episode_steps=spec.horizon,
                kwargs={"task": spec.name, "color_shift": color_shift},
            )


def env_table_markdown() -> str:
    """The table of every registered id as Markdown, for the README."""
    lines = [
        "| id | robosuite task | horizon | colour-perturbed objects | image cameras (size) |",
        "|---|---|---|---|---|",
    ]
    for spec in TASKS:
        cameras = (
            ", ".join(f"`{c}`" for c in spec.cameras) + f" ({spec.image_size}×{spec.image_size})"
        )
        for color_shift in (False, True):
            perturbed = ", ".join(spec.perturbed_objects) if color_shift else "—"
            lines.append(
                f"| `{spec.env_id(color_shift)}` | `{spec.robosuite_env}` | {spec.horizon} "
                f"| {perturbed} | {cameras} |"
            )
    return "\n".join(lines)
