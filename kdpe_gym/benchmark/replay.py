"""Re-run one recorded episode of a run directory and compare it with its stored record.

Every episode's numbers follow from its :class:`~kdpe_gym.benchmark.plan.EpisodeSpec` and the
run's :class:`~kdpe_gym.benchmark.config.BenchConfig` (``run.json``), so replaying it alone, on
the same machine, must give its stored record again, field for field, apart from the
:data:`~kdpe_gym.benchmark.store.TIMING_FIELDS`. When it does not, :func:`first_difference`
names the first field that differs and, for per-decision lists (``choices``), the first
decision at which the two runs part.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kdpe_gym.benchmark.config import BenchConfig
from kdpe_gym.benchmark.families import family_for_env, family_spec
from kdpe_gym.benchmark.plan import EpisodeSpec, plan_episodes
from kdpe_gym.benchmark.runner import run_group, set_torch_threads
from kdpe_gym.benchmark.store import CONFIG, TIMING_FIELDS, ResultStore, record_key
from kdpe_gym.errors import InputError

PER_DECISION_FIELDS: tuple[str, ...] = ("observation_digests", "population_digests", "choices")
"""Record fields holding one entry per decision of the episode, in the order a decision
computes them (for a diffusion policy: a digest of the inputs the model saw, a digest of the
population and scores it produced, the chosen member): a difference there is reported as the
first decision at which the runs part, naming the earliest of these that differs there."""


@dataclass(frozen=True)
class Replay:
    """One replayed episode.

    Attributes:
        spec: the episode, as the run's plan has it.
        stored: its record in the run directory.
        replayed: the record the replay produced (after the same JSON round trip).
        differing: the fields, timing fields excluded, whose values differ (sorted).
        message: ``"identical"`` or what differs first.
    """

    spec: EpisodeSpec
    stored: dict[str, Any]
    replayed: dict[str, Any]
    differing: tuple[str, ...]
    message: str

    @property
    def identical(self) -> bool:
        """Whether the replay reproduced every non-timing field."""
        return not self.differing


def _same(a: Any, b: Any) -> bool:
    """Equal as stored: JSON text with sorted keys (NaN equals NaN, floats bit for bit)."""
    return json.dumps(a, sort_keys=True, allow_nan=True) == json.dumps(
        b, sort_keys=True, allow_nan=True
    )


def differing_fields(stored: dict[str, Any], replayed: dict[str, Any]) -> tuple[str, ...]:
    """The fields of either record, timing fields excluded, whose values differ (sorted)."""
    keys = (stored.keys() | replayed.keys()) - set(TIMING_FIELDS)
    return tuple(sorted(k for k in keys if not _same(stored.get(k), replayed.get(k))))


def first_difference(stored: dict[str, Any], replayed: dict[str, Any]) -> str | None:
    """What differs first between two records of one episode, or ``None`` if nothing does.

    A per-decision list (:data:`PER_DECISION_FIELDS`) that differs is reported first, with the
    decision at which the lists part (the rest of a diverged episode differs because of it);
    otherwise the first differing field in sorted order, with both values."""
    fields = differing_fields(stored, replayed)
    if not fields:
        return None
    lists = [
        f
        for f in PER_DECISION_FIELDS
        if f in fields and isinstance(stored.get(f), list) and isinstance(replayed.get(f), list)
    ]
    field = min(lists, key=lambda f: _parting(stored[f], replayed[f])) if lists else fields[0]
    old, new = stored.get(field), replayed.get(field)
    others = f" ({len(fields)} fields differ: {', '.join(fields)})" if len(fields) > 1 else ""
    if isinstance(old, list) and isinstance(new, list):
        part = _parting(old, new)
        unit = "decision" if field in PER_DECISION_FIELDS else "index"
        here = [v[part] if part < len(v) else "(ended)" for v in (old, new)]
        return (
            f"{field} parts at {unit} {part}: stored {here[0]}, replayed {here[1]} "
            f"(lengths {len(old)} and {len(new)}){others}"
        )
    return f"{field}: stored {old!r}, replayed {new!r}{others}"


def _parting(old: list, new: list) -> int:
    """The first index at which two lists differ (the shorter length if one extends the other)."""
    return next(
        (i for i, (a, b) in enumerate(zip(old, new, strict=False)) if not _same(a, b)),
        min(len(old), len(new)),
    )


def select_spec(
    config: BenchConfig,
    episode: int,
    method: str | None = None,
    repeat: int | None = None,
    column: str | None = None,
) -> EpisodeSpec:
    """The one planned episode with index ``episode`` that the optional filters leave
    (``column`` is a report column label, e.g. ``"Lift ph"``, or a checkpoint path)."""

    def fits(spec: EpisodeSpec) -> bool:
        hooks = family_spec(family_for_env(spec.env_id)).behaviour()
        label = hooks.column_label({**spec.to_dict(), "variant": config.variant})
        return (
            spec.episode == episode
            and (method is None or spec.method == method)
            and (repeat is None or spec.repeat == repeat)
            and (column is None or column in (label, spec.checkpoint))
        )

    specs = [s for s in plan_episodes(config) if fits(s)]
    if not specs:
        raise InputError(
            f"the run has no episode {episode} with those filters (it plans episodes "
            f"0..{config.episodes - 1} of methods {', '.join(config.methods)})"
        )
    if len(specs) > 1:
        cells = sorted({f"{s.method} repeat {s.repeat} in {s.task} {s.quality}" for s in specs})
        raise InputError(
            f"episode {episode} names {len(specs)} recorded episodes ({'; '.join(cells)}): "
            "narrow it with --method, --repeat or --column"
        )
    return specs[0]


def rerun(spec: EpisodeSpec, config: BenchConfig) -> dict[str, Any]:
    """Run ``spec`` alone under ``config`` (one slot, the run's torch threads) in a scratch
    directory and return its record after the store's JSON round trip."""
    set_torch_threads(config.threads)
    records: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="kdpe-replay-") as scratch:
        run_group([spec], config, 1, Path(scratch), records.append)
    (record,) = records
    return json.loads(json.dumps(record, sort_keys=True, allow_nan=True))


def replay_episode(
    run_dir: str | Path,
    episode: int,
    method: str | None = None,
    repeat: int | None = None,
    column: str | None = None,
) -> Replay:
    """Replay one recorded episode of ``run_dir`` from the run's stored config and compare its
    record with the stored one (timing fields excluded)."""
    run_dir = Path(run_dir)
    if not (run_dir / CONFIG).is_file():
        raise InputError(f"{run_dir} holds no benchmark run ({CONFIG} missing)")
    store = ResultStore(run_dir)
    config = store.config()
    spec = select_spec(config, episode, method, repeat, column)
    stored = {record_key(r): r for r in store.records()}.get(spec.key)
    if stored is None:
        raise InputError(
            f"episode {episode} of {spec.method} repeat {spec.repeat} is planned but not "
            f"recorded in {run_dir} yet: resume the run first"
        )
    config.check_paths()
    replayed = rerun(spec, config)
    differing = differing_fields(stored, replayed)
    message = first_difference(stored, replayed) or "identical"
    return Replay(spec, stored, replayed, differing, message)
