"""Scoped seeding of the global random streams that robosuite 1.5.1 draws from.

robosuite 1.5.1 has no ``seed`` argument on its tasks: placement samplers, Lift's cube size and
the robot's initial joint noise draw from the **global** ``np.random`` (and a few tasks from
Python's ``random``). The only way to seed an episode without touching robosuite is to seed
those streams around the call and put them back afterwards, so a caller's own use of the global
generators is exactly as if the environment had never run. This module is the one place in the
package that seeds a global generator, and it always restores it.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


@contextmanager
def scoped_global_seed(seed: int) -> Iterator[None]:
    """Seed ``np.random`` and ``random`` with ``seed`` inside the block; restore them after.

    The previous states are restored even when the block raises.
    """
    if not 0 <= seed < 2**32:
        raise ValueError(f"seed must be in [0, 2**32), got {seed}")
    numpy_state = np.random.get_state()  # noqa: NPY002
    python_state = random.getstate()
    try:
        np.random.seed(seed)  # noqa: NPY002 - robosuite 1.5.1 reads the legacy global stream
        random.seed(seed)
        yield
    finally:
        np.random.set_state(numpy_state)  # noqa: NPY002
        random.setstate(python_state)
