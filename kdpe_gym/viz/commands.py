"""``kdpe-gym view rollout | dataset | grasp``: rerun recordings (and PNGs) of kdpe-gym data.

Every view writes a ``.rrd`` file (``--out``, default ``view.rrd``; open it with ``rerun
view.rrd``); ``--spawn`` streams to a native viewer instead, ``--serve`` to a browser viewer
(``rerun`` hosts both; add ``--out`` to keep a file as well). Bad input raises
:class:`~kdpe_gym.errors.InputError`, which the CLI prints as one line with exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from kdpe_gym.errors import InputError

DEFAULT_OUT = "view.rrd"
DEFAULT_IMAGE_CAMERAS = "agentview,robot0_eye_in_hand"
DEFAULT_CLOUD_CAMERAS = "agentview,frontview,sideview"


def _names(text: str | None) -> tuple[str, ...]:
    return tuple(s.strip() for s in (text or "").split(",") if s.strip())


def _floats(text: str | None, flag: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in _names(text))
    except ValueError as err:
        raise InputError(f"{flag} takes comma-separated numbers, got {text!r}") from err
    if not values or any(v <= 0 for v in values):
        raise InputError(f"{flag} takes positive bandwidths, got {text!r}")
    return values


def _episodes(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(v) for v in _names(text)]
    except ValueError as err:
        raise InputError(f"--episodes takes comma-separated integers, got {text!r}") from err


def _size(value: int) -> tuple[int, int]:
    if value < 16:
        raise InputError(f"--image-size must be at least 16 pixels, got {value}")
    return (value, value)


def _add_output_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        default=None,
        help=f"the .rrd recording to write (default {DEFAULT_OUT}; none with --spawn/--serve)",
    )
    sink = parser.add_mutually_exclusive_group()
    sink.add_argument("--spawn", action="store_true", help="open a native rerun viewer")
    sink.add_argument("--serve", action="store_true", help="serve a browser viewer (Ctrl-C ends)")
    parser.add_argument("--web-port", type=int, default=None, help="web viewer port (--serve)")
    parser.add_argument("--grpc-port", type=int, default=9876, help="rerun gRPC port")


def _open(args: argparse.Namespace, application_id: str, blueprint=None):
    """The recording the output flags ask for: ``--out`` (default ``view.rrd`` unless a
    viewer is asked for), ``--spawn`` or ``--serve``."""
    from kdpe_gym.viz.recording import open_recording

    out = args.out
    if out is None and not (args.spawn or args.serve):
        out = DEFAULT_OUT
    return open_recording(
        application_id,
        out,
        spawn=args.spawn,
        serve=args.serve,
        web_port=args.web_port,
        grpc_port=args.grpc_port,
        blueprint=blueprint,
    )


def _finish(recording, args: argparse.Namespace) -> None:
    """Keep a served recording available until Ctrl-C, then close it (and write the file)."""
    if args.serve:
        web = args.web_port or 9090
        # rerun names the route (/proxy until 0.46, /relay since): keep the one it gives
        grpc = recording.server_uri.rsplit(":", 1)[-1]
        print(
            f"serving {recording.server_uri}: open http://HOST:{web}/?url=rerun+http://HOST:"
            f"{grpc} in a browser (HOST: this machine), or run `rerun --connect "
            f"rerun+http://HOST:{grpc}`; Ctrl-C to stop",
            file=sys.stderr,
        )
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
    path = recording.close()
    if path is not None:
        print(f"wrote {path} (open it with: rerun {path})")
    elif args.spawn:
        print(f"streamed to the viewer at {recording.viewer_url} (no file: add --out FILE.rrd)")


def _rollout_settings(args: argparse.Namespace):
    """The rollout to replay (from ``--run``/``--episode`` or ``--checkpoint``/``--seed``) and
    the recorded choices to check it against (``None`` without a run directory)."""
    import torch

    from kdpe_gym.selection import Bandwidths
    from kdpe_gym.viz.rollout import RolloutSettings

    if args.run is not None:
        from kdpe_gym.viz.run_directory import episode_settings

        if args.episode is None:
            raise InputError("--run needs --episode (the episode number within the run)")
        bench = episode_settings(
            args.run, args.episode, args.method, args.quality, args.task, args.repeat
        )
        if bench.threads is not None and args.threads is None:
            torch.set_num_threads(bench.threads)  # the run's own count: same float reductions
        return bench.settings, bench.choices
    if args.checkpoint is None:
        raise InputError("pass --checkpoint CKPT (with --task/--seed) or --run DIR --episode I")
    if not Path(args.checkpoint).exists():
        raise InputError(f"checkpoint {args.checkpoint} does not exist")
    scheduler, _, steps = args.sampler.partition(":")
    if scheduler.upper() not in ("DDIM", "DDPM") or not steps.isdigit():
        raise InputError(f"--sampler must look like ddim:10 or ddpm:100, got {args.sampler!r}")
    task = args.task or "Lift"
    settings = RolloutSettings(
        checkpoint=args.checkpoint,
        env_id=task if "/" in task or ":" in task else f"kdpe_gym/{task}-v0",
        env_seed=args.seed,
        method=args.method or "kdpe",
        population=args.population,
        scheduler=scheduler.upper(),
        steps=int(steps),
        max_steps=args.max_steps,
        obs_mode=args.obs_mode,
        selection_seed=args.selection_seed,
        bandwidths=Bandwidths(),
        device=args.device,
    )
    return settings, None


def _rollout(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from kdpe_gym.viz.population import bandwidth_grid
    from kdpe_gym.viz.rollout import RolloutLogger, make_env, replay_rollout, rollout_blueprint
    from kdpe_gym.viz.scene import workspace_bounds

    settings, expected = _rollout_settings(args)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    layers = []
    if any(v is not None for v in (args.sigma_pos, args.sigma_rot, args.sigma_grip)):
        layers = bandwidth_grid(
            _floats(args.sigma_pos, "--sigma-pos"),
            _floats(args.sigma_rot, "--sigma-rot"),
            _floats(args.sigma_grip, "--sigma-grip"),
        )
    cameras = _names(args.cameras)
    image_size = _size(args.image_size)
    with _open(args, "kdpe_gym_rollout", rollout_blueprint(cameras)) as recording:
        env = make_env(settings)
        logger = RolloutLogger(
            recording.stream,
            color_by=args.color_by,
            bandwidths=settings.bandwidths,
            layers=layers,
            bounds=workspace_bounds(env),
        )
        _log_settings(recording.stream, settings, layers)
        try:
            with tqdm(desc="replaying", unit="step", disable=not sys.stderr.isatty()) as bar:
                for step in replay_rollout(
                    settings,
                    image_cameras=cameras,
                    cloud_cameras=_names(args.cloud_cameras),
                    image_size=image_size,
                    cloud_every=args.cloud_every,
                    env=env,
                ):
                    logger.log(step)
                    bar.update(1)
        finally:
            env.close()
        choices = [frame.view.index for frame in logger.frames]
        print(
            f"{settings.env_id} seed {settings.env_seed}, {settings.method}: {step.env_step} "
            f"steps, {len(choices)} decisions, success {bool(step.info.get('is_success'))}"
        )
        if expected is not None:
            if choices == expected:
                print(f"replay matches the run's records: the same {len(choices)} choices")
            else:
                print(
                    f"warning: the replay's choices {choices} differ from the recorded "
                    f"{expected} (a different torch thread count, device or library version "
                    "changes floating point results)",
                    file=sys.stderr,
                )
        if args.png is not None:
            _decision_png(args, logger.frames)
        _finish(recording, args)
    return 0


def _decision_png(args: argparse.Namespace, frames) -> None:
    """``--png``: decision ``--png-decision`` drawn with its bandwidth layers."""
    import numpy as np

    from kdpe_gym.viz.population import SCORE_LABELS, bandwidth_label
    from kdpe_gym.viz.static import Panel, decision_png

    if not frames:
        raise InputError("the rollout made no decision to draw")
    if not -len(frames) <= args.png_decision < len(frames):
        raise InputError(
            f"--png-decision {args.png_decision} is outside the {len(frames)} decisions"
        )
    frame = frames[args.png_decision]
    view = frame.view
    panels = [
        Panel(
            title=f"decision {view.decision} (step {view.env_step}): executed "
            f"#{view.index} ({view.method}), N={len(view)}",
            scores=frame.scores.get(args.color_by),
            highlight=view.index,
            label=SCORE_LABELS.get(args.color_by, "score"),
        )
    ]
    layer_label = "log p (Tr-KDPE)" if args.color_by == "tr-kdpe" else "log ρ (KDPE)"
    for bandwidths, values in frame.layers.values():
        winner = int(np.argmax(values))
        panels.append(
            Panel(
                title=f"{bandwidth_label(bandwidths)}: winner #{winner}",
                scores=values,
                highlight=winner,
                label=layer_label,
            )
        )
    decision_png(args.png, view, panels, frame.cloud, frame.eef_path)
    print(f"wrote {args.png}")


def _log_settings(stream, settings, layers) -> None:
    import rerun as rr

    lines = [
        "### rollout",
        f"- checkpoint: `{settings.checkpoint}`",
        f"- env: {settings.env_id}, seed {settings.env_seed}",
        f"- method: {settings.method}, N = {settings.population}, "
        f"{settings.scheduler.lower()}:{settings.steps}",
        f"- bandwidths: pos {settings.bandwidths.pos}, rot {settings.bandwidths.rot}, "
        f"grip {settings.bandwidths.grip}",
    ]
    if layers:
        lines.append("- bandwidth layers: " + ", ".join(f"{b}" for b in layers))
    stream.log(
        "rollout/info", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True
    )


def _dataset(args: argparse.Namespace) -> int:
    from kdpe_gym.manipulation.datasets.lerobot_io import DatasetError
    from kdpe_gym.viz.dataset import (
        dataset_task,
        load_demo_tracks,
        log_demo_overlay,
        log_scene_cloud,
        scene_cloud_of_seed,
    )
    from kdpe_gym.viz.static import demos_png

    for root in args.datasets:
        if not Path(root).exists():
            raise InputError(f"dataset {root} does not exist")
    try:
        tracks = []
        for root in args.datasets:
            tracks += load_demo_tracks(
                root, _episodes(args.episodes), list(_names(args.filter)) or None, args.seed
            )
    except DatasetError as err:
        raise InputError(str(err)) from err
    if not tracks:
        raise InputError(
            "no demonstration matches: check --episodes, --filter and --seed (a seed's "
            "demonstration is missing from a dataset when that attempt failed)"
        )
    if len(tracks) > args.max_episodes:
        raise InputError(
            f"{len(tracks)} demonstrations match; draw at most --max-episodes "
            f"{args.max_episodes} at once (narrow with --episodes, --filter or --seed)"
        )
    scene = None
    if args.scene:
        seeds = {t.seed for t in tracks}
        seed = args.seed if args.seed is not None else (seeds.pop() if len(seeds) == 1 else None)
        if seed is None:
            raise InputError("--scene needs one scene: pass --seed (the demonstrations differ)")
        task = args.task or dataset_task(args.datasets[0])
        if task is None:
            raise InputError("--scene needs the task of the dataset: pass --task")
        scene = (task, seed)
    with _open(args, "kdpe_gym_dataset") as recording:
        log_demo_overlay(recording.stream, tracks, animate=not args.no_animate)
        cloud = None
        if scene is not None:
            cloud = scene_cloud_of_seed(*scene)
            log_scene_cloud(recording.stream, cloud)
            print(f"scene of {scene[0]} seed {scene[1]}: {len(cloud[0])} points")
        if args.png is not None:
            demos_png(args.png, tracks, cloud)
            print(f"wrote {args.png}")
        print(
            f"{len(tracks)} demonstrations: "
            + ", ".join(t.name for t in tracks[:8])
            + (" …" if len(tracks) > 8 else "")
        )
        _finish(recording, args)
    return 0


def _grasp(args: argparse.Namespace) -> int:
    from kdpe_gym.viz.grasp import grasp_episode_png, log_grasp_episode, run_grasp_episode

    if args.completion is not None and not Path(args.completion).exists():
        raise InputError(f"completion checkpoint {args.completion} does not exist")
    env_kwargs = {} if args.split is None else {"split": args.split}
    with _open(args, "kdpe_gym_grasp") as recording:
        episode = run_grasp_episode(
            args.seed,
            completion=args.completion,
            env_kwargs=env_kwargs,
            execute=not args.no_execute,
            max_candidates=args.candidates,
        )
        log_grasp_episode(recording.stream, episode, frame_stride=args.frame_stride)
        info = episode.info
        completed = "" if episode.completed is None else f"{len(episode.completed)} completed, "
        print(
            f"seed {args.seed}: {info.get('model_name')} ({info.get('split')}), "
            f"{len(episode.partial)} visible points, {completed}{len(episode.positions)} "
            f"candidates, outcome {info.get('outcome')}"
        )
        if args.png is not None:
            grasp_episode_png(args.png, episode)
            print(f"wrote {args.png}")
        _finish(recording, args)
    return 0


def _with_env_defaults(handler):
    def run(args: argparse.Namespace) -> int:
        os.environ.setdefault("HF_HUB_OFFLINE", "1")
        os.environ.setdefault("MUJOCO_GL", "egl")
        return handler(args)

    return run


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``view`` with its ``rollout``, ``dataset`` and ``grasp`` sub-commands."""
    view = subparsers.add_parser(
        "view",
        help="rerun recordings of rollouts (populations, KDPE densities) and datasets",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kinds = view.add_subparsers(dest="view", metavar="KIND")

    rollout = kinds.add_parser(
        "rollout",
        help="replay a policy rollout: scene cloud, cameras, eef, every population",
        description="Replay a rollout from its seeds (a checkpoint and a seed, or a benchmark "
        "run directory and an episode) and record it.",
    )
    source = rollout.add_argument_group("what to replay")
    source.add_argument("--checkpoint", help="a LeRobot diffusion checkpoint")
    source.add_argument("--task", help="task (Lift) or env id; with --run: filters the episode")
    source.add_argument("--seed", type=int, default=0, help="env seed of the episode")
    source.add_argument("--method", help="dp, kdpe, tr-kdpe or kdpe-ood (default kdpe)")
    source.add_argument("--population", type=int, default=16, help="N, trajectories per decision")
    source.add_argument("--sampler", default="ddim:10", help="ddim:STEPS or ddpm:STEPS")
    source.add_argument("--max-steps", type=int, default=None, help="horizon override")
    source.add_argument("--obs-mode", default="low_dim", help="the checkpoint's observations")
    source.add_argument("--selection-seed", type=int, default=0, help="DP's draw seed")
    source.add_argument("--device", default="cpu")
    source.add_argument("--run", help="a `kdpe-gym bench --out` directory to replay from")
    source.add_argument("--episode", type=int, help="with --run: the episode number")
    source.add_argument("--quality", help="with --run: the column's quality (ph, mh)")
    source.add_argument("--repeat", type=int, default=0, help="with --run: the DP repeat")
    source.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    shown = rollout.add_argument_group("what to show")
    shown.add_argument(
        "--color-by",
        choices=("kdpe", "tr-kdpe", "none"),
        default="kdpe",
        help="the score colouring the population",
    )
    shown.add_argument("--sigma-pos", help="KDPE position bandwidths for extra layers (0.02,0.1)")
    shown.add_argument("--sigma-rot", help="rotation bandwidths for extra layers")
    shown.add_argument("--sigma-grip", help="gripper bandwidths for extra layers")
    shown.add_argument("--cameras", default=DEFAULT_IMAGE_CAMERAS, help="image cameras ('' none)")
    shown.add_argument(
        "--cloud-cameras", default=DEFAULT_CLOUD_CAMERAS, help="depth cameras of the scene cloud"
    )
    shown.add_argument("--image-size", type=int, default=128, help="render size (pixels)")
    shown.add_argument("--cloud-every", type=int, default=1, help="cloud every K decisions")
    shown.add_argument("--png", help="also draw one decision as a static PNG")
    shown.add_argument(
        "--png-decision", type=int, default=0, help="which decision the PNG shows (-1: last)"
    )
    _add_output_flags(rollout)
    rollout.set_defaults(func=_with_env_defaults(_rollout))

    dataset = kinds.add_parser(
        "dataset",
        help="demonstrations of kdpe-gym LeRobot datasets overlaid in 3D (ph against mh)",
        description="Overlay demonstrations of one or more kdpe-gym datasets. For one "
        "episode's videos and time series use LeRobot's own viewer: lerobot-dataset-viz "
        "--repo-id REPO --root DIR --episode-index I --save 1 --output-dir OUT.",
    )
    dataset.add_argument("datasets", nargs="+", help="dataset folders (kdpe-gym collect --out)")
    dataset.add_argument("--episodes", help="episode indices, comma-separated")
    dataset.add_argument("--filter", help="keep episodes matching every name (mh,worse)")
    dataset.add_argument("--seed", type=int, default=None, help="keep one scene seed")
    dataset.add_argument("--scene", action="store_true", help="add the scene's point cloud")
    dataset.add_argument("--task", help="task of the scene (default: the collection's)")
    dataset.add_argument("--max-episodes", type=int, default=60, help="refuse to draw more")
    dataset.add_argument("--no-animate", action="store_true", help="static paths only")
    dataset.add_argument("--png", help="also draw the overlay as a static PNG")
    _add_output_flags(dataset)
    dataset.set_defaults(func=_with_env_defaults(_dataset))

    grasp = kinds.add_parser(
        "grasp",
        help="a grasp-from-partial-view episode: clouds, candidate grasps, execution",
        description="Play one episode of kdpe_gym/GraspPartialView-v0 with the planner's best "
        "grasp (on the completed cloud with --completion) and record it.",
    )
    grasp.add_argument("--seed", type=int, default=0, help="episode seed (object and view)")
    grasp.add_argument("--split", help="object/view split of the env (default: the env's)")
    grasp.add_argument("--completion", help="a trained completion checkpoint (optional)")
    grasp.add_argument("--candidates", type=int, default=40, help="candidates drawn (best first)")
    grasp.add_argument("--no-execute", action="store_true", help="plan only, do not execute")
    grasp.add_argument("--frame-stride", type=int, default=2, help="keep every K-th frame")
    grasp.add_argument("--png", help="also draw the clouds and grasps as a static PNG")
    _add_output_flags(grasp)
    grasp.set_defaults(func=_with_env_defaults(_grasp))

    def no_kind(args: argparse.Namespace) -> int:
        view.print_help()
        return 2

    view.set_defaults(func=no_kind)
