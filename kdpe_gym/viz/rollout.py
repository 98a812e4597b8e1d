"""Replay a policy rollout from its seeds and log it to rerun: scene, cameras, eef, populations.

:func:`replay_rollout` rebuilds the rollout a benchmark episode ran — same env seed, same
diffusion noise per decision (``decision_generator(env seed, k)``), same selector seed — with
the public :class:`~kdpe_gym.manipulation.wrappers.policies.SelectionPolicy`. Nothing extra has to
be stored
by the benchmark: the populations are captured on the way by :class:`PopulationCapture`, a
sampler that hands every call to the checkpoint's sampler and keeps its result (a
:class:`~kdpe_gym.manipulation.wrappers.policies.DecisionRecord` keeps only the scored last
actions).

:class:`RolloutLogger` writes what a researcher analysing the policy looks at, on the
``env_step`` timeline:

- ``world/scene/cloud``: the scene as a point cloud fused from depth renders (at every
  decision, or every ``cloud_every`` decisions); ``world/cameras/<cam>``: the cameras (pinhole
  and pose) with their images;
- ``world/eef``: the end-effector path so far, its pose and gripper state;
- ``world/population``: at each decision all N trajectories (see
  :func:`kdpe_gym.viz.logging.log_population`) coloured by the chosen score, the executed one
  highlighted; ``world/bandwidths/<pos…_rot…_grip…>``: the same population re-scored with other
  KDPE bandwidths, each layer with its own winner;
- ``metrics/…``: per-decision scalars (score of the executed member, score gap, its rank,
  population spread, whether each bandwidth layer agrees with the executed choice).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr

from kdpe_gym.errors import InputError
from kdpe_gym.selection import ActionLayout, Bandwidths
from kdpe_gym.viz.colors import ScoreScale
from kdpe_gym.viz.logging import log_eef, log_point_cloud, log_population, log_world_frame
from kdpe_gym.viz.population import (
    SCORE_LABELS,
    PopulationView,
    bandwidth_label,
    population_spread,
    score_population,
)
from kdpe_gym.viz.scene import (
    CameraCapture,
    capture_cameras,
    robosuite_sim,
    scene_point_cloud,
)

TIMELINE = "env_step"


@dataclass(frozen=True)
class RolloutSettings:
    """Everything that determines a rollout (as a benchmark episode records it).

    Attributes:
        checkpoint: a LeRobot diffusion checkpoint (policy folder or run directory).
        env_id: the gymnasium id (``kdpe_gym/Lift-v0``).
        env_seed: the episode's scene seed; decision k's noise comes from (env_seed, k).
        method: ``dp``, ``kdpe``, ``tr-kdpe`` or ``kdpe-ood``.
        population: N, trajectories per decision.
        scheduler: ``"DDIM"`` or ``"DDPM"``; steps: denoising steps.
        max_steps: horizon override (``None``: the env's own).
        obs_mode: the observation mode the checkpoint was trained on.
        selection_seed: the stochastic selector's seed (the benchmark's ``selector_seed``).
        bandwidths: the selector's KDE bandwidths.
        device: torch device of the policy.
        env_kwargs: further ``gym.make`` keyword arguments.
    """

    checkpoint: str
    env_id: str = "kdpe_gym/Lift-v0"
    env_seed: int = 0
    method: str = "kdpe"
    population: int = 16
    scheduler: str = "DDIM"
    steps: int = 10
    max_steps: int | None = None
    obs_mode: str = "low_dim"
    selection_seed: int = 0
    bandwidths: Bandwidths = field(default_factory=Bandwidths)
    device: str = "cpu"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)


class PopulationCapture:
    """A population sampler that delegates to another and keeps the last population it drew.

    It changes nothing about sampling (same inputs, same generators, same outputs), so a
    :class:`~kdpe_gym.manipulation.wrappers.policies.SelectionPolicy` over it makes the same
    choices.
    """

    def __init__(self, sampler: Any) -> None:
        self.sampler = sampler
        self.last: Any = None

    @property
    def n_obs_steps(self) -> int:
        """The wrapped sampler's observations per decision."""
        return self.sampler.n_obs_steps

    @property
    def n_action_steps(self) -> int:
        """The wrapped sampler's executed actions per decision."""
        return self.sampler.n_action_steps

    @property
    def action_dim(self) -> int:
        """The wrapped sampler's action width."""
        return self.sampler.action_dim

    @property
    def input_features(self) -> dict[str, tuple[int, ...]]:
        """The wrapped sampler's observation keys and shapes."""
        return self.sampler.input_features

    def sample(self, observation: Any, n: int, generator: Any = None) -> Any:
        """Sample with the wrapped sampler and keep the population."""
        self.last = self.sampler.sample(observation, n, generator)
        return self.last


@dataclass(frozen=True)
class DecisionCapture:
    """One decision of the replayed rollout: the full population and the policy's record."""

    view: PopulationView
    record: Any


@dataclass(frozen=True)
class RolloutStep:
    """The state of the rollout at one env step, before its action is applied.

    Attributes:
        env_step: the step number (0 is the state after ``reset``).
        eef_position: (3,) grip-site position; eef_rotation: (3, 3) its rotation.
        gripper: the gripper command about to run (-1 open … +1 closed; the last one at the end).
        images: captures of the image cameras (upright RGB, depth, intrinsics and pose; the
            pose moves with a wrist camera).
        captures: RGB-D captures for the scene cloud (only at steps where one is due).
        decision: the decision taken at this step, if any.
        action: the action about to run (``None`` at the final step).
        info: the env's ``info`` of the step that led here.
    """

    env_step: int
    eef_position: np.ndarray
    eef_rotation: np.ndarray
    gripper: float
    images: list[CameraCapture]
    captures: list[CameraCapture]
    decision: DecisionCapture | None
    action: np.ndarray | None
    info: dict[str, Any]


def _eef_pose(env: Any, observation: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The grip-site pose (what absolute actions command) when the env offers it, otherwise
    the observed end-effector pose."""
    base = getattr(env, "unwrapped", env)
    if hasattr(base, "eef_pose"):
        position, rotation = base.eef_pose()
        return np.asarray(position), np.asarray(rotation)
    from kdpe_gym.geometry import quaternion_to_matrix

    quat = np.asarray(observation["robot0_eef_quat"], dtype=np.float64)
    return np.asarray(observation["robot0_eef_pos"], np.float64), quaternion_to_matrix(quat)


def build_policy(settings: RolloutSettings, layout: ActionLayout | None = None):
    """The benchmark's policy for ``settings``, over a :class:`PopulationCapture`.

    Returns ``(policy, capture)``.
    """
    from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
    from kdpe_gym.manipulation.wrappers.sampler import DiffusionPopulationSampler
    from kdpe_gym.selection import make_selector

    sampler = DiffusionPopulationSampler.from_pretrained(
        settings.checkpoint, settings.scheduler, settings.steps, settings.device
    )
    capture = PopulationCapture(sampler)
    layout = layout or ActionLayout()
    policy = SelectionPolicy(
        capture,
        make_selector(
            settings.method,
            layout=layout,
            bandwidths=settings.bandwidths,
            seed=settings.selection_seed,
        ),
        population_size=settings.population,
        seed=settings.env_seed,
        layout=layout,
        selection_seed=settings.selection_seed,
    )
    return policy, capture


def make_env(settings: RolloutSettings) -> Any:
    """``gym.make`` the rollout's env, rendering offscreen (for cameras and depth)."""
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)

    kwargs: dict[str, Any] = dict(settings.env_kwargs)
    if settings.env_id.startswith("kdpe_gym/"):
        kwargs.setdefault("obs_mode", settings.obs_mode)
        kwargs.setdefault("action_mode", "abs_rot6d")
        kwargs.setdefault("render_mode", "rgb_array")
    if settings.max_steps is not None:
        kwargs["max_episode_steps"] = settings.max_steps
    try:
        return gym.make(settings.env_id, **kwargs)
    except gym.error.Error as err:
        raise InputError(f"cannot make env {settings.env_id!r}: {err}") from err


def replay_rollout(
    settings: RolloutSettings,
    image_cameras: Sequence[str] = (),
    cloud_cameras: Sequence[str] = (),
    image_size: tuple[int, int] = (128, 128),
    cloud_every: int = 1,
    env: Any = None,
    policy: Any = None,
) -> Iterator[RolloutStep]:
    """Run the rollout of ``settings`` and yield every step with what there is to see.

    Args:
        image_cameras: cameras rendered at every step (``RolloutStep.images``).
        cloud_cameras: cameras whose RGB-D renders form the scene cloud, every ``cloud_every``
            decisions (``RolloutStep.captures``).
        image_size: (height, width) of those renders.
        env: an env to use instead of building one (it is then not closed here).
        policy: a ``(policy, capture)`` pair from :func:`build_policy` to use instead of
            building one.
    """
    if cloud_every < 1:
        raise InputError(f"cloud_every must be at least 1, got {cloud_every}")
    own_env = env is None
    env = make_env(settings) if env is None else env
    policy, capture = build_policy(settings) if policy is None else policy
    if (image_cameras or cloud_cameras) and robosuite_sim(env) is None:
        raise InputError(
            f"{settings.env_id} has no robosuite scene to render cameras from; "
            "pass no cameras (--cameras '' --cloud-cameras '')"
        )
    try:
        observation, info = env.reset(seed=settings.env_seed)
        policy.reset(seed=settings.env_seed)
        step, decisions, action = 0, 0, None
        while True:
            known = len(policy.records)
            action = policy.act(observation)
            decision = None
            if len(policy.records) > known:
                record = policy.records[-1]
                population = capture.last
                decision = DecisionCapture(
                    view=PopulationView(
                        actions=population.actions[0].detach().cpu().numpy(),
                        executed=population.executed,
                        index=int(record.index),
                        method=str(record.method),
                        decision=int(record.decision),
                        env_step=step,
                        episode_seed=int(record.episode_seed),
                        layout=policy.layout,
                    ),
                    record=record,
                )
                decisions += 1
            cloud_due = decision is not None and (decisions - 1) % cloud_every == 0
            yield _step(
                env,
                step,
                observation,
                action,
                decision,
                info,
                image_cameras,
                cloud_cameras if cloud_due else (),
                image_size,
            )
            observation, _, terminated, truncated, info = env.step(action)
            step += 1
            if terminated or truncated:
                yield _step(env, step, observation, None, None, info, image_cameras, (), image_size)
                return
    finally:
        if own_env:
            env.close()


def _step(
    env: Any,
    step: int,
    observation: Mapping[str, np.ndarray],
    action: np.ndarray | None,
    decision: DecisionCapture | None,
    info: Mapping[str, Any],
    image_cameras: Sequence[str],
    cloud_cameras: Sequence[str],
    image_size: tuple[int, int],
) -> RolloutStep:
    position, rotation = _eef_pose(env, observation)
    images = capture_cameras(env, image_cameras, image_size)
    captures = capture_cameras(env, cloud_cameras, image_size) if cloud_cameras else []
    gripper = float(action[-1]) if action is not None else float("nan")
    return RolloutStep(
        env_step=step,
        eef_position=position,
        eef_rotation=rotation,
        gripper=gripper,
        images=images,
        captures=captures,
        decision=decision,
        action=None if action is None else np.asarray(action),
        info=dict(info),
    )


@dataclass
class DecisionFrame:
    """What the static picture of one decision needs, kept by :class:`RolloutLogger`."""

    view: PopulationView
    scores: dict[str, np.ndarray]
    layers: dict[str, tuple[Bandwidths, np.ndarray]]
    cloud: tuple[np.ndarray, np.ndarray] | None
    eef_path: np.ndarray


@dataclass
class RolloutLogger:
    """Logs the steps of :func:`replay_rollout` to a recording (see the module docstring).

    Attributes:
        rec: the recording to write to.
        color_by: the score that colours the population: ``"kdpe"``, ``"tr-kdpe"`` or
            ``"none"``.
        bandwidths: the bandwidths of the main scores (the policy's).
        layers: further bandwidths, each re-scoring every decision as its own layer.
        bounds: crop box of the scene cloud, or ``None``.
        frames: one :class:`DecisionFrame` per logged decision (for static pictures).
    """

    rec: rr.RecordingStream
    color_by: str = "kdpe"
    bandwidths: Bandwidths = field(default_factory=Bandwidths)
    layers: Sequence[Bandwidths] = ()
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    frames: list[DecisionFrame] = field(default_factory=list)
    _path: list[np.ndarray] = field(default_factory=list)
    _cloud: tuple[np.ndarray, np.ndarray] | None = None

    def log(self, step: RolloutStep) -> None:
        """Log one step: cameras, eef, and the decision (if one was taken at this step)."""
        rec = self.rec
        if not self._path:
            log_world_frame(rec)
        rec.set_time(TIMELINE, sequence=step.env_step)
        self._path.append(np.asarray(step.eef_position, dtype=np.float64))
        grip = step.gripper if np.isfinite(step.gripper) else 0.0
        log_eef(rec, "world/eef", np.stack(self._path), step.eef_rotation, grip)
        shown = {capture.name for capture in step.images}
        for capture in [*step.images, *(c for c in step.captures if c.name not in shown)]:
            self._log_camera(capture)
        if step.captures:
            self._cloud = scene_point_cloud(step.captures, self.bounds)
            log_point_cloud(rec, "world/scene/cloud", *self._cloud, radius=0.003)
        if "is_success" in step.info:
            rec.log("metrics/success", rr.Scalars(float(bool(step.info["is_success"]))))
        if step.decision is not None:
            self._log_decision(step.decision.view)

    def _log_camera(self, capture: CameraCapture) -> None:
        path = f"world/cameras/{capture.name}"
        height, width = capture.depth.shape
        rotation = capture.camera_to_world[:3, :3]
        self.rec.log(
            path,
            rr.Transform3D(translation=capture.camera_to_world[:3, 3], mat3x3=rotation),
            rr.Pinhole(
                image_from_camera=capture.intrinsics,
                resolution=[width, height],
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.1,
            ),
        )
        self.rec.log(f"{path}/image", rr.Image(capture.rgb).compress(jpeg_quality=90))

    def _log_decision(self, view: PopulationView) -> None:
        rec = self.rec
        if len(view) < 2:  # a density needs two members: draw a single sample uncoloured
            log_population(rec, "world/population", view)
            self.frames.append(DecisionFrame(view, {}, {}, self._cloud, np.stack(self._path)))
            return
        scores = {
            name: score_population(view, name, self.bandwidths) for name in ("kdpe", "tr-kdpe")
        }
        coloring = None if self.color_by == "none" else scores[self.color_by]
        scale = None
        if coloring is not None:
            scale = ScoreScale.fit(coloring, SCORE_LABELS[self.color_by])
        log_population(rec, "world/population", view, coloring, scale)
        lines = [
            f"### decision {view.decision} (env step {view.env_step})",
            f"- executed: #{view.index} of {len(view)} ({view.method})",
        ]
        if scale is not None:
            lines.append(f"- colour: {scale.legend()}")
        for name, values in scores.items():
            chosen = float(values[view.index])
            rank = int((values > chosen).sum()) + 1
            rec.log(f"metrics/{name}/chosen", rr.Scalars(chosen))
            rec.log(f"metrics/{name}/gap", rr.Scalars(float(values.max() - values.min())))
            rec.log(f"metrics/{name}/chosen_rank", rr.Scalars(float(rank)))
            lines.append(f"- {SCORE_LABELS[name]}: executed {chosen:.4g}, rank {rank}")
        rec.log("metrics/spread_pos", rr.Scalars(population_spread(view)))
        layers: dict[str, tuple[Bandwidths, np.ndarray]] = {}
        layer_score = "tr-kdpe" if self.color_by == "tr-kdpe" else "kdpe"
        for bandwidths in self.layers:
            label = bandwidth_label(bandwidths)
            values = score_population(view, layer_score, bandwidths)
            winner = int(np.argmax(values))
            layer_view = dataclasses.replace(view, index=winner, method=f"{layer_score}@{label}")
            log_population(
                rec,
                f"world/bandwidths/{label}",
                layer_view,
                values,
                ScoreScale.fit(values, f"{SCORE_LABELS[layer_score]} @ {label}"),
                frame_waypoints=0,
            )
            rec.log(f"metrics/bandwidths/{label}/agrees", rr.Scalars(float(winner == view.index)))
            lines.append(f"- {label}: winner #{winner}")
            layers[label] = (bandwidths, values)
        rec.log("decision/info", rr.TextDocument("\n".join(lines), media_type="text/markdown"))
        self.frames.append(
            DecisionFrame(
                view=view,
                scores=scores,
                layers=layers,
                cloud=self._cloud,
                eef_path=np.stack(self._path),
            )
        )


def rollout_blueprint(cameras: Sequence[str]) -> Any:
    """The default viewer layout: the 3D world, the cameras, the metrics and the scores."""
    import rerun.blueprint as rrb

    side = [rrb.Spatial2DView(origin=f"world/cameras/{c}/image", name=c) for c in cameras]
    side += [
        rrb.TimeSeriesView(origin="metrics", name="per-decision scalars"),
        rrb.BarChartView(origin="world/population/scores", name="population scores"),
        rrb.TextDocumentView(origin="decision/info", name="decision"),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="robot view"),
            rrb.Vertical(*side),
            column_shares=[3, 2],
        )
    )
