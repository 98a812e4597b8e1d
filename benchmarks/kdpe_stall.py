"""Why does KDPE time out where DP succeeds? Replay a bench run's episodes with per-decision
records of the gripper and the hand, then branch the failures at single decisions (the
colour-shift time-outs).

``replay`` rebuilds each chosen (method, env seed) episode of a ``kdpe-gym bench`` run from its
records and ``run.json`` (same env id, horizon, observation mode, checkpoint, sampler,
population and selector seed), checks that every decision picks the member the bench recorded,
and stores per decision: the env step, the population's closing share and whether the pick
closes (:func:`kdpe_gym.selection.gripper_mode_diagnostic`), every member's rise (the height of
its last action above the hand) and, where the task has a cube, the hand's distance to it,
height above it, yaw relative to it, and the cube's rise since the start. Its table splits the
decisions into two phases:

- ``grasp``: the hand is open and within 2 cm of the cube horizontally. Does the selector pick
  a closing member as often as the population offers one?
- ``lift``: the gripper was closed by the previous pick and the cube is still down. Does it
  pick a member that lifts (ends ≥ 4 cm above the hand) as often as the population offers one?

A uniform pick (DP) is of a kind at the rate of its share; a selector far below the share it
was offered avoids that kind.

``branch`` takes the replayed failures of one method and, at up to ``--branches`` decisions per
phase where the population offers the kind and the pick is not of it, re-runs the episode from
its reset with that one decision forced, the selector unchanged everywhere else. The forced
member is the one the selector scores highest among:

- ``close`` / ``lift``: the members of the kind (its own choice within that mode);
- ``open`` / ``stay``: the members not of the kind, its own pick excluded (the control: a
  different member of the mode it was choosing).

The simulation and the noise are seeded, so each branch is the recorded episode up to the
forced decision. If forcing the kind rescues episodes and the control does not, the time-outs
come from the selector avoiding a minority mode. Both modes write one JSON line per episode to
``--out`` (rewritten atomically after each) and resume from it.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 python benchmarks/kdpe_stall.py replay \
        --run runs/cpu_image/bench_colorshift --methods dp kdpe --out runs/stall/replay.jsonl
    MUJOCO_GL=egl OMP_NUM_THREADS=1 python benchmarks/kdpe_stall.py branch \
        --run runs/cpu_image/bench_colorshift --method kdpe --branches 3 \
        --replays runs/stall/replay.jsonl --out runs/stall/branches.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from kdpe_bias import load_rows, save_rows  # the sibling script's atomic JSONL

# forced mode -> (phase it belongs to, the members it may force)
FORCED_MODES = {
    "close": ("grasp", "closing"),
    "open": ("grasp", "open"),
    "lift": ("lift", "lifting"),
    "stay": ("lift", "staying"),
}
LIFT_RISE = 0.04  # m: a member "lifts" when its last action ends this far above the hand
CUBE_LIFTED = 0.01  # m: the cube counts as lifted once it is this far above its start


def member_kinds(population, eef_z: float, lift_rise: float = LIFT_RISE) -> dict[str, np.ndarray]:
    """Which members close the gripper, which do not, which lift (their last action ends at
    least ``lift_rise`` above the hand) and which stay."""
    from kdpe_gym.selection import member_closes

    closes = member_closes(population)
    last = population[:, -1, 2]
    rise = np.asarray(last.cpu().numpy() if hasattr(last, "cpu") else last) - eef_z
    return {
        "closing": closes,
        "open": ~closes,
        "lifting": rise >= lift_rise,
        "staying": rise < lift_rise,
    }


class _ForcingSelector:
    """The bench's selector, except at one decision, where the pick is the member of the
    forced mode's kind that the selector scores highest (never its own pick for a control)."""

    def __init__(self, inner, decision: int, mode: str, lift_rise: float = LIFT_RISE) -> None:
        self.inner = inner
        self.decision = decision
        self.mode = mode
        self.lift_rise = lift_rise
        self.count = 0
        self.eef_z = 0.0  # set by the episode loop before each action

    def select(self, population, generator=None):
        from kdpe_gym.selection import Selection

        choice = self.inner.select(population, generator=generator)
        count, self.count = self.count, self.count + 1
        if count != self.decision:
            return choice
        allowed = member_kinds(population, self.eef_z, self.lift_rise)[FORCED_MODES[self.mode][1]]
        if self.mode in ("open", "stay"):
            allowed[int(choice.index)] = False
        if not allowed.any():
            raise RuntimeError(f"no member to force for {self.mode!r} at decision {count}")
        scores = np.asarray(
            choice.scores.cpu().numpy() if hasattr(choice.scores, "cpu") else choice.scores,
            dtype=np.float64,
        )
        index = int(np.argmax(np.where(allowed, scores, -np.inf)))
        return Selection(index=index, scores=choice.scores, method=choice.method)


def _bench_setup(run: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    config = json.loads((run / "run.json").read_text())
    records = load_rows(run / "records.jsonl")
    if not records:
        raise SystemExit(f"error: {run / 'records.jsonl'} holds no records: run kdpe-gym bench")
    return config, records


def _policy(config: dict[str, Any], record: dict[str, Any], forcing=None):
    from kdpe_gym.manipulation.wrappers.agents import cached_sampler
    from kdpe_gym.manipulation.wrappers.policies import SelectionPolicy
    from kdpe_gym.selection import make_selector

    scheduler, _, steps = str(config.get("sampler", "ddim:10")).partition(":")
    sampler = cached_sampler(record["checkpoint"], scheduler.upper(), int(steps or 10), "cpu")
    seed = int(record["selector_seed"])
    selector = make_selector(record["method"], seed=seed)
    if forcing is not None:
        selector = _ForcingSelector(selector, *forcing)
    return SelectionPolicy(
        sampler,
        selector,
        population_size=int(config["population"]),
        seed=seed,
        selection_seed=seed,
    )


def _env(config: dict[str, Any], record: dict[str, Any], envs: dict):
    import gymnasium as gym

    import kdpe_gym  # noqa: F401  (registers the ids)

    key = (record["env_id"], record["max_steps"])
    if key not in envs:
        envs[key] = gym.make(
            record["env_id"],
            obs_mode=config.get("obs_mode", "low_dim"),
            max_episode_steps=int(record["max_steps"]),
            disable_env_checker=True,
        )
    return envs[key]


def _folded_yaw(matrices: np.ndarray, cube: np.ndarray) -> np.ndarray:
    """Yaw of each frame's x axis relative to the cube's, folded to [-45, 45) degrees: the
    cube's faces repeat every 90 degrees, so 0 = fingers square to a face, ±45 = on the
    diagonal."""
    yaw = np.degrees(np.arctan2(matrices[..., 1, 0], matrices[..., 0, 0]))
    relative = yaw - np.degrees(np.arctan2(cube[1, 0], cube[0, 0]))
    return (relative + 45.0) % 90.0 - 45.0


def _hand_and_cube(env, obs) -> dict[str, Any]:
    """The finger gap and, where the task has a cube, the hand's horizontal distance to it,
    height above it and folded yaw relative to it (with the cube's pose, for the members)."""
    from kdpe_gym.geometry import quaternion_to_matrix

    eef = np.asarray(obs["robot0_eef_pos"], dtype=np.float64)
    fingers = np.asarray(obs["robot0_gripper_qpos"], dtype=np.float64)
    out: dict[str, Any] = {"finger_gap": float(fingers[0] - fingers[-1]), "eef": eef}
    robosuite_env = getattr(env.unwrapped, "robosuite_env", None)
    body = getattr(robosuite_env, "cube_body_id", None)
    if body is None:
        return {
            **out,
            "cube_xy": None,
            "cube_height": None,
            "hand_yaw": None,
            "cube_z": None,
            "cube": None,
        }
    cube = np.asarray(robosuite_env.sim.data.body_xpos[body], dtype=np.float64)
    cube_rot = np.asarray(robosuite_env.sim.data.body_xmat[body], dtype=np.float64).reshape(3, 3)
    hand_rot = quaternion_to_matrix(np.asarray(obs["robot0_eef_quat"], dtype=np.float64))
    return {
        **out,
        "cube_xy": float(np.linalg.norm(eef[:2] - cube[:2])),
        "cube_height": float(eef[2] - cube[2]),
        "hand_yaw": float(_folded_yaw(hand_rot, cube_rot)),
        "cube_z": float(cube[2]),
        "cube": cube_rot,
    }


def _members(last_actions: np.ndarray, hand: dict[str, Any]) -> dict[str, list[float] | None]:
    """Each member's last action: its rise above the hand (m) and folded yaw (degrees)."""
    from kdpe_gym.geometry import rotation_6d_to_matrix

    rises = (last_actions[:, 2] - hand["eef"][2]).tolist()
    if hand["cube"] is None:
        return {"member_rises": rises, "member_yaws": None}
    rotations = rotation_6d_to_matrix(np.asarray(last_actions[:, 3:9], dtype=np.float64))
    return {"member_rises": rises, "member_yaws": _folded_yaw(rotations, hand["cube"]).tolist()}


def _episode(env, policy, seed: int) -> dict[str, Any]:
    """One episode with the per-decision gripper and hand record; success at any step."""
    from kdpe_gym.selection import gripper_mode_diagnostic

    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    success = bool(info.get("is_success", False))
    steps, decisions = 0, []
    cube_start = None
    while True:
        seen = len(policy.records)
        hand = _hand_and_cube(env, obs)
        if cube_start is None:
            cube_start = hand["cube_z"]
        if isinstance(policy.selector, _ForcingSelector):
            policy.selector.eef_z = float(hand["eef"][2])
        action = policy.act(obs)
        if len(policy.records) > seen:
            record = policy.records[-1]
            # the KDE's support: each member's last executed action, as a 1-step slice
            diag = gripper_mode_diagnostic(record.last_actions[:, None, :], int(record.index))
            decisions.append(
                {
                    "step": steps,
                    "choice": int(record.index),
                    "share": float(diag.share),
                    "chosen_closes": bool(diag.chosen_closes),
                    **{k: v for k, v in hand.items() if k not in ("eef", "cube", "cube_z")},
                    "cube_rise": None if cube_start is None else hand["cube_z"] - cube_start,
                    **_members(np.asarray(record.last_actions), hand),
                }
            )
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        success = success or bool(info.get("is_success", False))
        if terminated or truncated:
            return {"success": success, "steps": steps, "decisions": decisions}


def _select(records, methods, seeds, failed_only) -> list[dict[str, Any]]:
    chosen = [r for r in records if r["method"] in methods and r.get("repeat", 0) == 0]
    if seeds:
        chosen = [r for r in chosen if r["env_seed"] in set(seeds)]
    if failed_only:
        lost = {r["env_seed"] for r in chosen if not r["success"]}
        chosen = [r for r in chosen if r["env_seed"] in lost]
    return sorted(chosen, key=lambda r: (r["env_seed"], methods.index(r["method"])))


def run_replay(args: argparse.Namespace) -> list[dict[str, Any]]:
    """Each chosen bench episode again, with the per-decision gripper record."""
    config, records = _bench_setup(Path(args.run))
    out = Path(args.out)
    rows = load_rows(out)
    done = {(r["method"], r["env_seed"]) for r in rows}
    plan = [
        r
        for r in _select(records, args.methods, args.seeds, args.failed_only)
        if (r["method"], r["env_seed"]) not in done
    ]

    def row(record: dict[str, Any], result: dict[str, Any], _context: None) -> dict[str, Any]:
        choices = [d["choice"] for d in result["decisions"]]
        return {
            "method": record["method"],
            "env_seed": record["env_seed"],
            "env_id": record["env_id"],
            "bench_success": record["success"],
            "matches_bench": choices == record["choices"]
            and result["success"] == record["success"],
            **result,
        }

    return _run_plan(config, [(r, None, None) for r in plan], rows, out, "replay", row)


def _run_plan(config, plan, rows, out: Path, desc: str, make_row) -> list[dict[str, Any]]:
    """Run each (bench record, forcing or None, context) episode, append
    ``make_row(record, result, context)`` with its wall time to ``rows`` and rewrite ``out``
    after each."""
    from tqdm import tqdm

    envs: dict = {}
    try:
        for record, forcing, context in tqdm(plan, desc=desc, unit="episode", dynamic_ncols=True):
            env = _env(config, record, envs)
            policy = _policy(config, record, forcing=forcing)
            start = time.perf_counter()
            result = _episode(env, policy, int(record["env_seed"]))
            row = make_row(record, result, context)
            rows.append({**row, "wall_time": time.perf_counter() - start})
            save_rows(out, rows)
    finally:
        for env in envs.values():
            env.close()
    return rows


def phase_decisions(decisions: list[dict[str, Any]], phase: str, near: float = 0.02) -> list[int]:
    """The decisions of a phase. ``grasp``: the hand is open (the previous pick did not close)
    and, where the task has a cube, within ``near`` metres of it horizontally. ``lift``: the
    previous pick closed and the cube has not been lifted yet."""
    out = []
    for i, d in enumerate(decisions):
        closed = i > 0 and decisions[i - 1]["chosen_closes"]
        if phase == "grasp" and not closed and (d["cube_xy"] is None or d["cube_xy"] <= near):
            out.append(i)
        if phase == "lift" and closed and (d["cube_rise"] is None or d["cube_rise"] < CUBE_LIFTED):
            out.append(i)
    return out


def _lifts(d: dict[str, Any], lift_rise: float) -> tuple[float, bool]:
    rises = np.asarray(d["member_rises"])
    return float(np.mean(rises >= lift_rise)), bool(rises[d["choice"]] >= lift_rise)


def _offered(d: dict[str, Any], phase: str, lift_rise: float) -> tuple[float, bool]:
    """(share of the phase's wanted kind in the population, whether the pick is of it)."""
    return (d["share"], d["chosen_closes"]) if phase == "grasp" else _lifts(d, lift_rise)


def branch_points(
    decisions: list[dict[str, Any]], phase: str, count: int, lift_rise: float = LIFT_RISE
) -> list[int]:
    """Up to ``count`` decisions spread evenly over a phase's decisions where part of the
    population would close (grasp) or lift (lift) and the pick does not."""
    candidates = [
        i
        for i in phase_decisions(decisions, phase)
        if 0 < _offered(decisions[i], phase, lift_rise)[0]
        and not _offered(decisions[i], phase, lift_rise)[1]
    ]
    if not candidates or count < 1:
        return []
    picks = np.linspace(0, len(candidates) - 1, min(count, len(candidates)))
    return sorted({candidates[round(float(p))] for p in picks})


def run_branches(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The failures of ``--method`` re-run with one decision forced, per mode."""
    config, records = _bench_setup(Path(args.run))
    by_key = {(r["method"], r["env_seed"]): r for r in records if r.get("repeat", 0) == 0}
    replays = [
        r for r in load_rows(Path(args.replays)) if r["method"] == args.method and not r["success"]
    ]
    if not replays:
        raise SystemExit(f"error: {args.replays} holds no failed {args.method} replays")
    out = Path(args.out)
    rows = load_rows(out)
    done = {(r["env_seed"], r["decision"], r["mode"]) for r in rows}
    plan = [
        (replay, decision, mode)
        for replay in replays
        for mode in args.modes
        for decision in branch_points(
            replay["decisions"], FORCED_MODES[mode][0], args.branches, args.lift_rise
        )
        if (replay["env_seed"], decision, mode) not in done
    ]

    def row(_record: dict[str, Any], result: dict[str, Any], context) -> dict[str, Any]:
        replay, decision, mode = context
        at = replay["decisions"][decision]
        before = [d["choice"] for d in result["decisions"][:decision]]
        return {
            "method": args.method,
            "env_seed": replay["env_seed"],
            "decision": decision,
            "step": at["step"],
            "share": _offered(at, FORCED_MODES[mode][0], args.lift_rise)[0],
            "mode": mode,
            "same_prefix": before == [d["choice"] for d in replay["decisions"][:decision]],
            "success": result["success"],
            "steps": result["steps"],
        }

    episodes = [
        (by_key[(args.method, r["env_seed"])], (d, m, args.lift_rise), (r, d, m))
        for r, d, m in plan
    ]
    return _run_plan(config, episodes, rows, out, "branch", row)


def replay_table(
    rows: list[dict[str, Any]], near: float = 0.02, lift_rise: float = LIFT_RISE
) -> str:
    """Per (method, outcome, phase): decisions, the mean share of the wanted kind (closing in
    the grasp phase, lifting in the lift phase), the rate at which the pick is of that kind,
    and the pick's rise against the population median's (Markdown)."""
    lines = [
        "| method | outcome | episodes | phase | decisions | share closing / lifting "
        "(= a uniform pick's rate) | pick closes / lifts | pick rise (cm) | median member rise "
        "(cm) | replay = bench |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for method in dict.fromkeys(r["method"] for r in rows):
        for outcome in (True, False):
            mine = [r for r in rows if r["method"] == method and r["success"] is outcome]
            matches = sum(bool(r["matches_bench"]) for r in mine)
            for phase in ("grasp", "lift"):
                picked = [
                    r["decisions"][i]
                    for r in mine
                    for i in phase_decisions(r["decisions"], phase, near)
                ]
                if not picked:
                    continue
                offered = np.array([_offered(d, phase, lift_rise) for d in picked], dtype=float)
                pick_rise = [d["member_rises"][d["choice"]] for d in picked]
                median_rise = [np.median(d["member_rises"]) for d in picked]
                lines.append(
                    f"| {method} | {'success' if outcome else 'failure'} | {len(mine)} | "
                    f"{phase} | {len(picked)} | {offered[:, 0].mean():.3f} | "
                    f"{offered[:, 1].mean():.3f} | {100 * np.mean(pick_rise):.1f} | "
                    f"{100 * np.mean(median_rise):.1f} | {matches} / {len(mine)} |"
                )
    return "\n".join(lines)


def branch_table(rows: list[dict[str, Any]]) -> str:
    """Successes per forced mode, with the branch points (Markdown)."""
    lines = [
        "| forced at one decision | branches | episodes rescued | same prefix as the replay |",
        "|---|---:|---:|---:|",
    ]
    for mode in FORCED_MODES:
        mine = [r for r in rows if r["mode"] == mode]
        if mine:
            scenes = {r["env_seed"] for r in mine if r["success"]}
            lines.append(
                f"| {mode} member | {len(mine)} | {sum(r['success'] for r in mine)} "
                f"({len(scenes)} scenes) | {sum(r['same_prefix'] for r in mine)} / {len(mine)} |"
            )
    lines += ["", "| env seed | decision | step | share of the kind | forced | success | steps |"]
    lines.append("|---:|---:|---:|---:|---|---|---:|")
    for r in sorted(rows, key=lambda r: (r["env_seed"], r["decision"], r["mode"])):
        lines.append(
            f"| {r['env_seed']} | {r['decision']} | {r['step']} | {r['share']:.2f} | "
            f"{r['mode']} | {r['success']} | {r['steps']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="mode", required=True)
    for mode in ("replay", "branch"):
        p = sub.add_parser(mode)
        p.add_argument("--run", required=True, help="a kdpe-gym bench output folder")
        p.add_argument("--out", required=True, help="JSONL file (resumed when it exists)")
        p.add_argument("--threads", type=int, default=1)
        p.add_argument("--table-only", action="store_true", help="print the table of --out")
    replay = sub.choices["replay"]
    replay.add_argument("--methods", nargs="+", default=["dp", "kdpe"])
    replay.add_argument("--seeds", type=int, nargs="*", default=None, help="env seeds (all)")
    replay.add_argument(
        "--failed-only", action="store_true", help="only scenes some chosen method failed"
    )
    replay.add_argument("--near", type=float, default=0.02, help="table: metres from the cube")
    branch = sub.choices["branch"]
    branch.add_argument("--method", default="kdpe")
    branch.add_argument("--replays", required=True, help="the replay mode's --out")
    branch.add_argument(
        "--branches", type=int, default=3, help="forced decisions per failure and mode"
    )
    branch.add_argument(
        "--modes", nargs="+", choices=list(FORCED_MODES), default=list(FORCED_MODES)
    )
    for p in (replay, branch):
        p.add_argument("--lift-rise", type=float, default=LIFT_RISE, help="metres: a member lifts")
    args = parser.parse_args()
    if not (Path(args.run) / "run.json").is_file():
        raise SystemExit(f"error: {args.run} is not a kdpe-gym bench folder (no run.json)")

    import torch

    torch.set_num_threads(args.threads)
    if args.mode == "replay":
        rows = load_rows(Path(args.out)) if args.table_only else run_replay(args)
        print(replay_table(rows, args.near, args.lift_rise))
    else:
        rows = load_rows(Path(args.out)) if args.table_only else run_branches(args)
        print(branch_table(rows))


if __name__ == "__main__":
    main()
