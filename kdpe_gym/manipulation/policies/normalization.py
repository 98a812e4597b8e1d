"""Normalization statistics that do not blow near-constant dimensions up to [-1, 1].

LeRobot's min-max normalization maps ``[min, max]`` to ``[-1, 1]``. For a dimension that barely
moves in the data (the tilt components of a top-down gripper's quaternion, some rotation-6D
entries) that range is a few millimetres wide, so sensor noise or a tiny policy error becomes a
unit-sized signal. :func:`widen_min_max` widens every ``[min, max]`` narrower than a minimum
range symmetrically around its midpoint before the statistics reach LeRobot's processors, so the
checkpoint's saved stats already carry the fix and LeRobot's own normalizer needs no change.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

DEFAULT_MIN_RANGE = 0.1
"""Smallest ``max - min`` kept per dimension (in the data's units: metres, rot6d entries, ...)."""


def widen_min_max(
    stats: Mapping[str, Mapping[str, Any]],
    keys: Iterable[str],
    min_range: float = DEFAULT_MIN_RANGE,
) -> dict[str, dict[str, Any]]:
    """A copy of ``stats`` whose ``min``/``max`` of ``keys`` span at least ``min_range``.

    Dimensions already wider (or already widened) are untouched; narrower ones keep their
    midpoint. Other
    statistics (mean, std, quantiles, counts) and other keys are copied unchanged.
    """
    if not np.isfinite(min_range) or min_range <= 0:
        raise ValueError(f"min_range must be a positive number, got {min_range}")
    out = {k: dict(v) for k, v in stats.items()}
    for key in keys:
        if key not in out:
            raise KeyError(f"no statistics for {key!r}; the dataset has {sorted(stats)}")
        entry = out[key]
        if "min" not in entry or "max" not in entry:
            raise KeyError(f"statistics for {key!r} lack min/max (they have {sorted(entry)})")
        lo = np.asarray(entry["min"], dtype=np.float64)
        hi = np.asarray(entry["max"], dtype=np.float64)
        mid = (lo + hi) / 2
        # A range already widened (to float precision) is left alone, so widening twice (our
        # loop, then the policy type's processor) changes nothing, bit for bit.
        narrow = (hi - lo) < min_range * (1 - 1e-5)
        half = np.where(narrow, min_range / 2, (hi - lo) / 2)
        dtype = (
            np.asarray(entry["min"]).dtype
            if np.asarray(entry["min"]).dtype.kind == "f"
            else np.float32
        )
        entry["min"] = (mid - half).astype(dtype)
        entry["max"] = (mid + half).astype(dtype)
    return out


def widen_for_config(
    stats: Mapping[str, Mapping[str, Any]] | None, config: Any, min_range: float
) -> dict[str, dict[str, Any]] | None:
    """``stats`` widened on every feature a LeRobot policy ``config`` normalizes min-max.

    Used by the policy types' processor factories, so the fix applies wherever LeRobot builds
    the processors (``lerobot-train`` included). ``None`` (no statistics yet) passes through.
    """
    if stats is None:
        return None
    features = {**config.input_features, **config.output_features}
    keys = []
    for key, feature in features.items():
        mode = config.normalization_mapping.get(feature.type.value)
        if key in stats and getattr(mode, "value", mode) == "MIN_MAX":
            keys.append(key)
    return widen_min_max(stats, keys, min_range)
