"""The report's figures from the shared side-by-side table: which traces each figure draws."""

import numpy as np
import pandas as pd

from vestim.layout import estimate_column
from vestim.report.figures import display_times, time_figures
from vestim.report.series import series_from_wide


def _wide(samples=500, with_extras=False):
    rng = np.random.default_rng(3)
    t = np.arange(samples) * 1e-3
    frame = {"t": t, "vx": 20 + t, "vy": 0.1 * np.sin(t), "yaw_rate": 0.2 * np.sin(t), "steer": 0.01 * np.sin(t), "ax": rng.normal(size=samples),
             "omega_fl": 60 + t, "omega_fr": 60 + t, "mu_fl": np.ones(samples)}  # fmt: skip
    frame[estimate_column("a", "vx_hat")] = frame["vx"] + 0.01
    frame[estimate_column("a", "vy_hat")] = frame["vy"]
    frame[estimate_column("a", "yaw_rate_hat")] = frame["yaw_rate"]
    frame[estimate_column("a", "status")] = np.where(t > 0.3, "held", "ok")
    frame[estimate_column("b", "vx_hat")] = frame["vx"] - 0.01  # a vx-only reference
    if with_extras:
        frame[estimate_column("a", "mu_hat_fl")] = np.full(samples, 0.8)
        frame[estimate_column("a", "ay_bias_hat")] = np.full(samples, 0.1)
    return pd.DataFrame(frame)


def _traces(figure):
    return len(figure.data)


def test_each_figure_draws_the_truth_and_what_each_estimator_estimates():
    series = series_from_wide(_wide())
    assert list(series.estimators) == ["a", "b"]
    assert set(series.estimators["a"].states) == {"vx", "vy", "yaw_rate"} and set(series.estimators["b"].states) == {"vx"}
    figures = time_figures(series, 3000)
    assert set(figures) == {"estimates", "errors", "inputs", "status"}
    # vx: truth, a, b; vy: truth, a; sideslip: truth, a; yaw rate: truth, a
    assert _traces(figures["estimates"]) == 3 + 2 + 2 + 2
    assert _traces(figures["errors"]) == 2 + 1 + 1 + 1
    assert _traces(figures["inputs"]) == 5  # steer, ax, omega_fl, omega_fr, mu_fl
    assert _traces(figures["status"]) == 1


def test_the_status_band_colours_each_estimator_by_its_labels():
    figures = time_figures(series_from_wide(_wide()), 3000)
    band = figures["status"].data[0]
    assert list(band.y) == ["a"]
    z = np.asarray(band.z)[0]
    assert set(np.unique(z)) == {0, 1} and z[-1] == 1 and z[0] == 0  # "ok" then "held"
    assert list(band.colorbar.ticktext) == ["ok", "held"]


def test_friction_and_offset_estimates_get_their_own_figure():
    figures = time_figures(series_from_wide(_wide(with_extras=True)), 3000)
    assert _traces(figures["further-estimates"]) == 2
    assert "further-estimates" not in time_figures(series_from_wide(_wide()), 3000)


def test_a_long_series_is_drawn_decimated():
    figures = time_figures(series_from_wide(_wide(samples=20_000)), 1000)
    assert all(len(trace.x) <= 1000 for trace in figures["estimates"].data)


def test_times_are_halved_in_size_only_where_that_moves_nothing_visible():
    assert display_times(np.arange(3000) * 1e-3).dtype == np.float32
    epoch = 1.7e9 + np.arange(3000) * 1e-3  # a log on an absolute clock
    assert display_times(epoch).dtype == np.float64


def test_the_axes_follow_the_estimates_not_the_drifting_open_loop_integral():
    """The open-loop integral drifts (a bias integrated): drawn, but the vx and vy panels' axes span the truth and the estimates."""
    from vestim.estimators.references import OPEN_LOOP

    frame = _wide()
    frame[estimate_column(OPEN_LOOP, "vx_hat")] = frame["vx"] + 40.0 * frame["t"] ** 2 * 1e3
    frame[estimate_column(OPEN_LOOP, "vy_hat")] = frame["vy"] - 30.0 * frame["t"]
    figures = time_figures(series_from_wide(frame), 3000)
    for figure, low, high in ((figures["estimates"], 20.0, 20.6), (figures["errors"], -0.02, 0.02)):
        span = figure.layout.yaxis.range
        assert span is not None and low - 0.1 <= span[0] and span[1] <= high + 0.1, span  # not the open loop's 10,000 m/s
        assert any(trace.name == OPEN_LOOP for trace in figure.data)
    assert time_figures(series_from_wide(_wide()), 3000)["estimates"].layout.yaxis.range is None  # without it, plotly's own
