"""Steps per second of the kdpe_gym environments against the raw robosuite envs they wrap.

Two tables, printed as Markdown:

1. Low-dim, no rendering: for every task, the raw robosuite env (robosuite's default OSC delta
   controller, same construction options) against ``gym.make(id, action_mode="delta")`` (same
   controller, so the difference is the wrapper) and ``gym.make(id)`` (absolute rot6d actions,
   which adds the rotation conversion). Overhead target: ≤ 10 %. Side-by-side rates on a
   shared machine are noisy, so the last column also times the robosuite step from inside the
   wrapper's own steps and reports the wrapper's cost per step directly.
2. Image observations (two cameras, 84×84 by default): the wrapper with its fast renderer
   against the same wrapper with robosuite's default rendering, and the raw robosuite env with
   cameras. Target: ≥ 3× faster.

Each configuration is timed in several interleaved rounds and the best round is kept, which
damps the noise of a shared machine. Usage::

    MUJOCO_GL=egl python benchmarks/envs.py [--tasks Lift Can] [--steps 200] [--image-steps 30]
"""

from __future__ import annotations

import argparse
import importlib
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import kdpe_gym  # noqa: F401  (registers the ids)
from kdpe_gym.contracts.control import CONTROL_FREQUENCY_HZ
from kdpe_gym.registry import TASKS, TaskSpec
from kdpe_gym.seeding import scoped_global_seed

Stepper = Callable[[], None]


def raw_robosuite_env(spec: TaskSpec, cameras: tuple[str, ...] = (), image_size: int = 84):
    """The robosuite env as one would make it by hand (default controller, delta actions)."""
    import robosuite

    if spec.module is not None:
        importlib.import_module(spec.module)
    with scoped_global_seed(0):
        env = robosuite.make(
            spec.robosuite_env,
            robots=spec.robot,
            has_renderer=False,
            has_offscreen_renderer=bool(cameras),
            use_camera_obs=bool(cameras),
            camera_names=list(cameras) or "agentview",
            camera_heights=image_size,
            camera_widths=image_size,
            use_object_obs=True,
            reward_shaping=False,
            control_freq=CONTROL_FREQUENCY_HZ,
            horizon=10**9,
            ignore_done=True,
        )
        env.reset()
    return env


def raw_stepper(env) -> Stepper:
    """Step a raw robosuite env with a zero delta action (hold still, gripper neutral)."""
    action = np.zeros(env.action_spec[0].shape)
    return lambda: env.step(action)


def gym_stepper(env: gym.Env) -> Stepper:
    """Step a kdpe_gym env with an action that holds its pose."""
    env.reset(seed=0)
    if env.unwrapped.action_mode == "delta":
        action = np.zeros(7, dtype=np.float32)
    else:
        action = env.unwrapped.hold_action()
    return lambda: env.step(action)


def wrapper_cost(env: gym.Env, steps: int) -> tuple[float, float]:
    """(wrapper µs/step, robosuite µs/step) measured inside the same steps.

    The robosuite env's ``step`` is timed from within the wrapper's own calls, so the
    difference is the wrapper's cost per step whatever else the machine is doing.
    """
    robosuite_env = env.unwrapped.robosuite_env
    inner_step = robosuite_env.step
    spent = [0.0]

    def timed_step(action):
        start = time.perf_counter()
        result = inner_step(action)
        spent[0] += time.perf_counter() - start
        return result

    step = gym_stepper(env)
    for _ in range(20):
        step()
    robosuite_env.step = timed_step
    try:
        start = time.perf_counter()
        for _ in range(steps):
            step()
        total = time.perf_counter() - start
    finally:
        del robosuite_env.step  # back to the class's method
    return (total - spent[0]) / steps * 1e6, spent[0] / steps * 1e6


def steps_per_second(steppers: dict[str, Stepper], steps: int, rounds: int, warmup: int) -> dict:
    """Best-of-``rounds`` steps/s of each stepper, rounds interleaved across steppers."""
    for step in steppers.values():
        for _ in range(warmup):
            step()
    best = dict.fromkeys(steppers, 0.0)
    for _ in range(rounds):
        for name, step in steppers.items():
            start = time.perf_counter()
            for _ in range(steps):
                step()
            best[name] = max(best[name], steps / (time.perf_counter() - start))
    return best


def low_dim_table(tasks: list[str], steps: int, rounds: int) -> str:
    """Markdown table 1: wrapper overhead without rendering, one row per task."""
    lines = [
        "| task | raw robosuite (steps/s) | `delta` env (steps/s) | overhead | "
        "`abs_rot6d` env (steps/s) | overhead | wrapper cost per step, `delta` / `abs_rot6d` |",
        "|---|---|---|---|---|---|---|",
    ]
    for spec in (s for s in TASKS if s.name in tasks):
        raw = raw_robosuite_env(spec)
        delta = gym.make(spec.env_id(), action_mode="delta")
        absolute = gym.make(spec.env_id())
        rates = steps_per_second(
            {"raw": raw_stepper(raw), "delta": gym_stepper(delta), "abs": gym_stepper(absolute)},
            steps,
            rounds,
            warmup=20,
        )
        over_delta = rates["raw"] / rates["delta"] - 1
        over_abs = rates["raw"] / rates["abs"] - 1
        cost_delta, inner_delta = wrapper_cost(delta, steps)
        cost_abs, inner_abs = wrapper_cost(absolute, steps)
        lines.append(
            f"| {spec.name} | {rates['raw']:.0f} | {rates['delta']:.0f} | {over_delta:+.1%} "
            f"| {rates['abs']:.0f} | {over_abs:+.1%} "
            f"| {cost_delta:.0f} µs ({cost_delta / inner_delta:.1%}) "
            f"/ {cost_abs:.0f} µs ({cost_abs / inner_abs:.1%}) |"
        )
        for env in (raw, delta, absolute):
            env.close()
    return "\n".join(lines)


def image_table(task: str, steps: int, rounds: int, image_size: int) -> str:
    """Markdown table 2: fast renderer against robosuite's default rendering, two cameras."""
    spec = next(s for s in TASKS if s.name == task)
    common = {"obs_mode": "image", "action_mode": "delta", "image_size": image_size}
    fast = gym.make(spec.env_id(), **common, render_settings="fast")
    default = gym.make(spec.env_id(), **common, render_settings="robosuite")
    raw = raw_robosuite_env(spec, cameras=spec.cameras, image_size=image_size)
    rates = steps_per_second(
        {"fast": gym_stepper(fast), "default": gym_stepper(default), "raw": raw_stepper(raw)},
        steps,
        rounds,
        warmup=5,
    )
    cameras = " + ".join(spec.cameras)
    lines = [
        f"| {task}, {cameras}, {image_size}×{image_size} | steps/s | speed-up vs default |",
        "|---|---|---|",
        f"| raw robosuite (default rendering) | {rates['raw']:.1f} "
        f"| {rates['raw'] / rates['default']:.2f}× |",
        f'| env, `render_settings="robosuite"` | {rates["default"]:.1f} | 1.00× |',
        f'| env, `render_settings="fast"` (default) | {rates["fast"]:.1f} '
        f"| {rates['fast'] / rates['default']:.2f}× |",
    ]
    for env in (fast, default, raw):
        env.close()
    return "\n".join(lines)


def main() -> None:
    """Parse the options, run both benchmarks and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--tasks", nargs="+", default=[s.name for s in TASKS], help="task names (default: all)"
    )
    parser.add_argument("--steps", type=int, default=200, help="timed low-dim steps per round")
    parser.add_argument("--image-steps", type=int, default=30, help="timed image steps per round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (best kept)")
    parser.add_argument("--image-task", default="Lift", help="task of the image benchmark")
    parser.add_argument("--image-size", type=int, default=84, help="square image side")
    parser.add_argument(
        "--only", choices=("all", "low-dim", "image"), default="all", help="which table to run"
    )
    args = parser.parse_args()
    if args.only in ("all", "low-dim"):
        print("Low-dim observations, no rendering (best of rounds):\n")
        print(low_dim_table(args.tasks, args.steps, args.rounds))
    if args.only in ("all", "image"):
        print("\nImage observations (best of rounds):\n")
        print(image_table(args.image_task, args.image_steps, args.rounds, args.image_size))


if __name__ == "__main__":
    main()
