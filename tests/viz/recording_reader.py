"""Read a rerun recording back with rerun's own reader, for assertions in the viz tests.

``rerun.chunk.RrdReader`` streams the recording's chunks; each chunk converts to an Arrow record
batch with one column per component and one per timeline. The rows of an entity are gathered
here as plain Python dicts (colours are rerun's packed ``0xRRGGBBAA`` integers).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import rerun.chunk as rrc


def read_recording(path: str | Path) -> dict[str, list[dict]]:
    """Every logged row, by entity path (``"/world/population/trajectories"``), in time order
    of the ``env_step`` (or ``frame``) timeline where the entity has one."""
    rows: dict[str, list[dict]] = defaultdict(list)
    for chunk in rrc.RrdReader(path).stream():
        rows[chunk.entity_path] += chunk.to_record_batch().to_pylist()
    for entity, values in rows.items():
        for timeline in ("env_step", "frame"):
            if values and timeline in values[0]:
                values.sort(key=lambda r, t=timeline: r[t])
                break
        rows[entity] = values
    return dict(rows)


def unpack_colors(packed: list[int]) -> np.ndarray:
    """rerun's packed RGBA integers as (N, 4) uint8."""
    p = np.asarray(packed, dtype=np.uint64)
    return np.stack([(p >> s) & 0xFF for s in (24, 16, 8, 0)], axis=1).astype(np.uint8)
