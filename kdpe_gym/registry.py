"""The one table of kdpe-gym environments and their registration with Gymnasium.

Every row of :data:`ENVS` is one task, whole: its entry point, its family, its defaults and
what the rest of the package needs to know about it. A manipulation row (:class:`TaskSpec`)
yields two ids, the task and its colour-perturbed twin (``kdpe_gym/Lift-v0``,
``kdpe_gym/Lift-ColorShift-v0``), and names its language instruction, scripted expert and
evaluation horizons; a row of another family (:class:`FamilyEnvSpec`) yields one id.

Adding a robosuite task = its task class (``kdpe_gym.manipulation.envs.tasks``) + its expert
(``kdpe_gym.manipulation.datasets.experts``) + one :class:`TaskSpec` row here. Adding an env family
= its
env class + its :class:`FamilyEnvSpec` rows. Registration stores only strings, so
``import kdpe_gym`` imports neither robosuite nor MuJoCo nor torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from kdpe_gym.errors import InputError

NAMESPACE = "kdpe_gym"
ROBOSUITE_ENTRY_POINT = "kdpe_gym.manipulation.envs.robosuite_env:RobosuiteTaskEnv"
ENTRY_POINT = ROBOSUITE_ENTRY_POINT  # the manipulation family's (kept for existing imports)

MANIPULATION = "manipulation"
GRASPING = "grasping"
RETRIEVAL = "retrieval"
FAMILIES: tuple[str, ...] = (MANIPULATION, GRASPING, RETRIEVAL)
FAMILY_DECLARATIONS: dict[str, str] = {
    MANIPULATION: "kdpe_gym.manipulation.family",
    GRASPING: "kdpe_gym.grasping.family",
    RETRIEVAL: "kdpe_gym.retrieval.family",
}
"""Each family's declaration module (its ``FAMILY``: methods, report, env defaults, options);
the benchmark discovers the families through this table and imports none of them itself."""
"""The env families; the benchmark chooses its records' metrics and report layout by family."""


@dataclass(frozen=True)
class TaskSpec:
    """One robosuite manipulation task: the env, its evaluation defaults, instruction, expert.

    Attributes:
        name: short task name; the ids are ``kdpe_gym/{name}-v0`` and
            ``kdpe_gym/{name}-ColorShift-v0``.
        robosuite_env: the name robosuite's registry knows the task class by (``suite.make``).
        horizon: default ``max_episode_steps`` (the robomimic / KDPE evaluation horizon, ph).
        instruction: the language instruction (LeRobot's ``task`` string of every frame).
        expert: the scripted expert as ``"module:function"`` (a waypoint script), or None.
        mh_horizon: the evaluation horizon for policies trained on ``mh`` data (RoboMimic:
            500 for Lift/Can/Square), or None for ``horizon``.
        quick_horizon: the horizon of the CPU-budget main job, or None for ``horizon``.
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

    family: ClassVar[str] = MANIPULATION
    entry_point: ClassVar[str] = ROBOSUITE_ENTRY_POINT

    name: str
    robosuite_env: str
    horizon: int
    instruction: str
    perturbed_objects: tuple[str, ...]
    perturbed_bodies: tuple[str, ...]
    expert: str | None = None
    mh_horizon: int | None = None
    quick_horizon: int | None = None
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

    def env_ids(self) -> tuple[str, ...]:
        """Every id this row registers."""
        return (self.env_id(False), self.env_id(True))

    def registrations(self) -> list[tuple[str, int | None, dict[str, Any]]]:
        """``(id, max_episode_steps, kwargs)`` for each id of this row."""
        return [
            (self.env_id(shift), self.horizon, {"task": self.name, "color_shift": shift})
            for shift in (False, True)
        ]

    def eval_horizon(self, quality: str = "ph") -> int:
        """The thesis' evaluation horizon for a policy trained on ``quality`` data."""
        if quality == "mh" and self.mh_horizon is not None:
            return self.mh_horizon
        return self.horizon


@dataclass(frozen=True)
class FamilyEnvSpec:
    """One env of a non-robosuite family (grasping, retrieval): one id, its class, defaults.

    Attributes:
        name: the id is ``kdpe_gym/{name}-v0``.
        family: one of :data:`FAMILIES`.
        entry_point: ``"module:Class"`` of the env (imported only when the env is made).
        description: one line for the README's table.
        horizon: ``max_episode_steps`` (a TimeLimit), or None when the env ends its episodes
            itself (one grasp; the queries running out).
        kwargs: default keyword arguments of the env, as ``(name, value)`` pairs.
    """

    name: str
    family: str
    entry_point: str
    description: str
    horizon: int | None = None
    kwargs: tuple[tuple[str, object], ...] = field(default=())

    def env_id(self) -> str:
        """The Gymnasium id of this env."""
        return f"{NAMESPACE}/{self.name}-v0"

    def env_ids(self) -> tuple[str, ...]:
        """Every id this row registers (one)."""
        return (self.env_id(),)

    def registrations(self) -> list[tuple[str, int | None, dict[str, Any]]]:
        """``(id, max_episode_steps, kwargs)`` of this row's id."""
        return [(self.env_id(), self.horizon, dict(self.kwargs))]


EnvRow = TaskSpec | FamilyEnvSpec
"""A row of :data:`ENVS`."""

TASKS: tuple[TaskSpec, ...] = (
    TaskSpec(
        name="Lift",
        robosuite_env="Lift",
        horizon=400,
        instruction="lift the cube",
        expert="kdpe_gym.manipulation.datasets.experts.lift:script",
        mh_horizon=500,
        quick_horizon=300,
        perturbed_objects=("cube",),
        perturbed_bodies=("cube_",),
    ),
    TaskSpec(
        name="Can",
        robosuite_env="PickPlaceCan",
        horizon=400,
        instruction="pick up the can and place it in its bin",
        expert="kdpe_gym.manipulation.datasets.experts.can:script",
        mh_horizon=500,
        perturbed_objects=("can",),
        perturbed_bodies=("Can_",),
        workspace_low=(-0.30, -0.55, 0.80),
        workspace_high=(0.40, 0.55, 1.35),
    ),
    TaskSpec(
        name="Square",
        robosuite_env="NutAssemblySquare",
        horizon=400,
        instruction="fit the square nut onto the square peg",
        expert="kdpe_gym.manipulation.datasets.experts.square:script",
        mh_horizon=500,
        perturbed_objects=("square nut",),
        perturbed_bodies=("SquareNut_",),
        workspace_low=(-0.35, -0.40, 0.82),
    ),
    TaskSpec(
        name="ToolHang",
        robosuite_env="ToolHang",
        horizon=700,
        instruction="insert the frame into the stand and hang the tool on it",
        expert="kdpe_gym.manipulation.datasets.experts.tool_hang:script",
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
        instruction="put the coffee pod into the machine and close the lid",
        expert="kdpe_gym.manipulation.datasets.experts.coffee:script",
        perturbed_objects=("coffee pod",),
        perturbed_bodies=("coffee_pod_",),
        module="kdpe_gym.manipulation.envs.tasks",
    ),
    TaskSpec(
        name="StackThree",
        robosuite_env="StackThree",
        horizon=700,
        instruction="stack the three cubes",
        expert="kdpe_gym.manipulation.datasets.experts.stack_three:script",
        perturbed_objects=("cube A", "cube B", "cube C"),
        perturbed_bodies=("cubeA_", "cubeB_", "cubeC_"),
        module="kdpe_gym.manipulation.envs.tasks",
    ),
    TaskSpec(
        name="ThreePieceAssembly",
        robosuite_env="ThreePieceAssembly",
        horizon=700,
        instruction="assemble the three pieces",
        expert="kdpe_gym.manipulation.datasets.experts.three_piece_assembly:script",
        perturbed_objects=("base", "piece 1", "piece 2"),
        perturbed_bodies=("base_", "piece_1_", "piece_2_"),
        module="kdpe_gym.manipulation.envs.tasks",
    ),
    TaskSpec(
        name="Stack",
        robosuite_env="Stack",
        horizon=400,
        instruction="stack the red cube on the green cube",
        expert="kdpe_gym.manipulation.datasets.experts.stack:script",
        mh_horizon=500,
        perturbed_objects=("cube A", "cube B"),
        perturbed_bodies=("cubeA_", "cubeB_"),
    ),
)
"""Every manipulation task; append a row to add one (MimicGen rows name
``module="kdpe_gym.manipulation.envs.tasks"``). Lift's ``quick_horizon`` (300, 3.3x the mean length
of the
scripted mh demos) keeps the main job inside its CPU budget."""

FAMILY_ENVS: tuple[FamilyEnvSpec, ...] = (
    FamilyEnvSpec(
        name="GraspPartialView",
        family=GRASPING,
        entry_point="kdpe_gym.grasping.env:GraspPartialViewEnv",
        description="one object seen by a depth camera; the action is one 6-DoF grasp",
    ),
    FamilyEnvSpec(
        name="PersonalizedRetrieval",
        family=RETRIEVAL,
        entry_point="kdpe_gym.retrieval.env:PersonalizedRetrievalEnv",
        description="ConCon-Chi-style personalized text-to-image retrieval; one query a step",
    ),
)
"""The rows of the grasping and retrieval families."""

ENVS: tuple[EnvRow, ...] = (*TASKS, *FAMILY_ENVS)
"""The one table: every row of every family (``register_envs`` registers exactly these)."""


def env_spec(name_or_id: str) -> EnvRow:
    """Find a row of any family by task name, robosuite name or env id."""
    for spec in ENVS:
        names = {spec.name, *spec.env_ids()}
        if isinstance(spec, TaskSpec):
            names.add(spec.robosuite_env)
        if name_or_id in names:
            return spec
    known = ", ".join(spec.name for spec in ENVS)
    raise InputError(
        f"unknown task {name_or_id!r}; known tasks: {known} (or add a row to kdpe_gym.registry)"
    )


def task_spec(task: str) -> TaskSpec:
    """Find a manipulation row by task name (``"Lift"``), robosuite name (``"PickPlaceCan"``)
    or env id."""
    spec = env_spec(task)
    if not isinstance(spec, TaskSpec):
        known = ", ".join(row.name for row in TASKS)
        raise InputError(f"{task!r} is a {spec.family} env, not a manipulation task ({known})")
    return spec


def instruction_for(task: str) -> str:
    """The language instruction of a manipulation task (the name itself for unknown tasks, e.g.
    a robomimic file of a task this package does not register)."""
    for spec in TASKS:
        if task in (spec.name, spec.robosuite_env, *spec.env_ids()):
            return spec.instruction
    return task


def register_envs() -> None:
    """Register every id of every row with Gymnasium; calling it again registers nothing twice.

    Cheap: only strings are stored, the simulators are imported when an environment is made.
    """
    from gymnasium.envs.registration import register, registry

    for spec in ENVS:
        for env_id, horizon, kwargs in spec.registrations():
            if env_id in registry:
                continue
            register(
                id=env_id,
                entry_point=spec.entry_point,
                max_episode_steps=horizon,
                kwargs=kwargs,
            )


def env_table_markdown() -> str:
    """The table of every registered id as Markdown, for the README."""
    lines = [
        "| id | family | task | horizon (ph / mh) | colour-perturbed objects "
        "| image cameras (size) |",
        "|---|---|---|---|---|---|",
    ]
    for spec in TASKS:
        cameras = (
            ", ".join(f"`{c}`" for c in spec.cameras) + f" ({spec.image_size}×{spec.image_size})"
        )
        horizon = f"{spec.horizon} / {spec.eval_horizon('mh')}"
        for color_shift in (False, True):
            perturbed = ", ".join(spec.perturbed_objects) if color_shift else "—"
            lines.append(
                f"| `{spec.env_id(color_shift)}` | {spec.family} | `{spec.robosuite_env}` "
                f"| {horizon} | {perturbed} | {cameras} |"
            )
    for row in FAMILY_ENVS:
        lines.append(f"| `{row.env_id()}` | {row.family} | {row.description} | — | — | — |")
    return "\n".join(lines)
