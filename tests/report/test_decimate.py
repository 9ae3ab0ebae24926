"""The min/max envelope that long series are drawn as: every peak kept, every point a real sample."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.report.decimate import Buckets


def test_a_short_series_is_drawn_whole():
    t = np.linspace(0.0, 1.0, 101)
    buckets = Buckets.for_length(t.size, 200)
    assert not buckets.decimated
    x, y = buckets.envelope(t, np.sin(t))
    assert np.array_equal(x, t) and np.array_equal(y, np.sin(t))


@settings(max_examples=60, deadline=None)
@given(samples=st.integers(2, 5000), max_points=st.integers(2, 600), seed=st.integers(0, 2**31))
def test_the_envelope_keeps_each_bucket_extremes_in_time_order(samples, max_points, seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5, 1.5, samples))
    values = rng.normal(size=samples).cumsum()
    buckets = Buckets.for_length(samples, max_points)
    x, y = buckets.envelope(t, values)
    assert x.size <= max_points and x.size == y.size
    assert np.all(np.diff(x) >= 0)  # time order
    index = np.searchsorted(t, x)
    assert np.array_equal(t[index], x) and np.array_equal(values[index], y)  # real samples
    assert y.max() == values.max() and y.min() == values.min()  # every peak kept
    if buckets.decimated:
        for b in range(buckets.count):
            part = values[b * buckets.size : (b + 1) * buckets.size]
            assert {y[2 * b], y[2 * b + 1]} == {part.min(), part.max()}


def test_non_finite_samples_are_skipped_and_an_empty_bucket_is_a_gap():
    t = np.arange(40.0)
    values = np.arange(40.0)
    values[3] = np.inf
    values[10:20] = np.nan
    buckets = Buckets.for_length(40, 8)  # 4 buckets of 10
    x, y = buckets.envelope(t, values)
    assert y[0] == 0.0 and y[1] == 9.0  # the inf left out
    assert np.isnan(y[2]) and np.isnan(y[3])
    assert list(y[4:]) == [20.0, 29.0, 30.0, 39.0]


def test_a_status_band_shows_the_worst_code_of_each_bucket():
    codes = np.zeros(30, dtype=np.int16)
    codes[14] = 2
    codes[25] = 1
    buckets = Buckets.for_length(30, 6)  # 3 buckets of 10
    assert list(buckets.worst(codes)) == [0, 2, 1]
    assert list(buckets.starts(np.arange(30.0))) == [0.0, 10.0, 20.0]


def test_bad_shapes_are_refused():
    buckets = Buckets.for_length(10, 4)
    with pytest.raises(ValueError):
        buckets.envelope(np.arange(9.0), np.arange(9.0))
    with pytest.raises(ValueError):
        Buckets.for_length(10, 1)
