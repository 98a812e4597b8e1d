"""Minimum-range widening of min-max statistics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kdpe_gym.manipulation.policies.normalization import widen_min_max


def test_narrow_dimensions_are_widened_around_their_midpoint():
    stats = {
        "action": {
            "min": np.array([0.0, 0.99], np.float32),
            "max": np.array([1.0, 1.01], np.float32),
            "mean": np.array([0.5, 1.0], np.float32),
        },
        "other": {"min": np.array([0.0]), "max": np.array([0.0])},
    }
    out = widen_min_max(stats, ["action"], min_range=0.2)
    np.testing.assert_allclose(out["action"]["min"], [0.0, 0.9], atol=1e-6)
    np.testing.assert_allclose(out["action"]["max"], [1.0, 1.1], atol=1e-6)
    assert out["action"]["min"].dtype == np.float32
    np.testing.assert_array_equal(out["action"]["mean"], stats["action"]["mean"])
    np.testing.assert_array_equal(out["other"]["max"], [0.0])  # untouched key
    np.testing.assert_allclose(stats["action"]["min"], [0.0, 0.99])  # input not modified


@given(
    lo=st.floats(-10, 10),
    width=st.floats(0, 5),
    min_range=st.floats(1e-3, 1.0),
)
def test_widened_range_contains_the_data_and_is_at_least_min_range(lo, width, min_range):
    stats = {"x": {"min": np.array([lo]), "max": np.array([lo + width])}}
    out = widen_min_max(stats, ["x"], min_range)["x"]
    assert out["max"][0] - out["min"][0] >= min(min_range, max(width, min_range)) - 1e-6
    assert out["min"][0] <= lo + 1e-9 and out["max"][0] >= lo + width - 1e-9


def test_errors_name_the_problem():
    with pytest.raises(KeyError, match="no statistics for 'action'"):
        widen_min_max({}, ["action"])
    with pytest.raises(KeyError, match="lack min/max"):
        widen_min_max({"action": {"mean": np.zeros(1)}}, ["action"])
    with pytest.raises(ValueError, match="positive"):
        widen_min_max({}, [], min_range=0)
