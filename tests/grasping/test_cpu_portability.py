"""The numerically sensitive grasping tests pass under other BLAS kernels and SIMD paths.

Machines differ in CPU (AVX-512 or not), and numpy's bundled OpenBLAS picks its kernels at run
time, so the same seed gives last-bit differences between machines. These tests re-run the
planner's pinned reference and the upright-box episode in a fresh interpreter with OpenBLAS's
generic x86-64 kernel (``OPENBLAS_CORETYPE=Prescott``, SSE3 only, safe on any x86-64 CPU) and
with numpy's dispatched SIMD paths turned off (``NPY_DISABLE_CPU_FEATURES``), which brings the
arithmetic of this machine close to that of an older or a different one.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SENSITIVE = (
    "tests/grasping/test_planner_reference.py",
    "tests/grasping/test_agents_report.py::"
    "test_oracle_and_partial_view_grasp_an_upright_box_on_any_cpu",
)


def _dispatched_features() -> list[str]:
    """numpy's SIMD features found on this CPU beyond its baseline (the ones it dispatches)."""
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_features__

    return [f for f, on in __cpu_features__.items() if on and f not in __cpu_baseline__]


def _variants() -> list[tuple[str, dict[str, str]]]:
    out = [("openblas-prescott", {"OPENBLAS_CORETYPE": "Prescott"})]
    features = _dispatched_features()
    if features:
        out.append(("numpy-baseline-simd", {"NPY_DISABLE_CPU_FEATURES": ",".join(features)}))
    return out


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86-64 kernels")
@pytest.mark.parametrize("name,extra", _variants(), ids=[v[0] for v in _variants()])
def test_sensitive_tests_pass_with_other_kernels(name: str, extra: dict[str, str]) -> None:
    env = {**os.environ, **extra, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *SENSITIVE]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{name}: {extra}\n{done.stdout[-3000:]}\n{done.stderr[-2000:]}"
    assert " passed" in done.stdout and "failed" not in done.stdout.splitlines()[-1]
