"""Signals at their own rates put on one time base: the method, the delays, the gaps, the union table and the lag check."""

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.io.columns import load_column_map
from vestim.io.logs import read_log
from vestim.io.signals import GAP_PERIODS, align, lag
from vestim.layout import LOG_REQUIRED

REQUIRED = tuple(name for name in LOG_REQUIRED if name != "t")


def test_linear_is_exact_on_a_line_and_hold_never_reads_ahead():
    imu = np.arange(0.0, 1.0, 0.01)
    slow = np.arange(0.003, 1.0, 0.02)
    series = {"ax": (imu, 2.0 * imu), "steer": (slow, 3.0 * slow + 1.0), "omega_fl": (slow, 3.0 * slow + 1.0)}
    base, columns = align(series, {"omega_fl": "hold"}, {}, ("ax", "steer", "omega_fl"), None, "x")
    assert base[0] >= slow[0] and base[-1] <= slow[-1]  # nothing extrapolated
    assert np.array_equal(columns["ax"], 2.0 * base)  # the time base is the IMU's own samples
    assert np.allclose(columns["steer"], 3.0 * base + 1.0, atol=1e-12)  # linear: exact on a line
    held_time = (columns["omega_fl"] - 1.0) / 3.0
    assert np.all(held_time <= base + 1e-12)  # hold: the last sample at or before each time, never one after
    assert np.all(base - held_time < 0.02 + 1e-12)


def test_a_delay_moves_a_signal_earlier_and_a_rate_makes_a_uniform_base():
    times = np.arange(0.0, 2.0, 0.01)
    late = times + 0.04
    series = {"ax": (times, np.sin(times)), "steer": (late, np.sin(times))}
    base, columns = align(series, {}, {"steer": 0.04}, ("ax", "steer"), 50.0, "x")
    assert np.allclose(np.diff(base), 0.02)
    assert np.allclose(columns["steer"], columns["ax"], atol=1e-3)
    _, undelayed = align(series, {}, {}, ("ax", "steer"), 50.0, "x")
    assert np.max(np.abs(undelayed["steer"] - undelayed["ax"])) > 0.03


def test_a_gap_leaves_its_times_missing_and_disjoint_signals_are_refused():
    times = np.arange(0.0, 1.0, 0.01)
    kept = (times < 0.4) | (times > 0.4 + GAP_PERIODS * 0.01 + 0.05)
    base, columns = align({"ax": (times, times), "steer": (times[kept], times[kept])}, {}, {}, ("ax", "steer"), None, "x")
    missing = base[np.isnan(columns["steer"])]
    assert missing.size and missing.min() > 0.39 and missing.max() < 0.51
    with pytest.raises(InputError, match="do not overlap"):
        align({"ax": (times, times), "steer": (times + 5.0, times)}, {}, {}, ("ax", "steer"), None, "x")


def test_the_lag_of_one_signal_behind_another():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 30.0, 0.01)
    signal = np.convolve(rng.normal(size=t.size + 200), np.ones(40) / 40, mode="same")
    reference = np.interp(t, t, signal[: t.size])
    lagging = np.interp(t - 0.043, t, signal[: t.size])
    delay, correlation = lag(t, reference, lagging, 0.3)
    assert delay == pytest.approx(0.043, abs=0.002) and correlation > 0.99
    assert lag(t, lagging, reference, 0.3)[0] == pytest.approx(-0.043, abs=0.002)


def test_a_union_table_is_read_signal_by_signal(tmp_path, paper_log):
    """Rows that carry only the signals sampled then (the rest empty): each column on its own times, then aligned."""
    drive = paper_log.iloc[:20000:10].reset_index(drop=True)  # 100 Hz
    union = drive.copy()
    for name in ("omega_fl", "omega_fr", "omega_rl", "omega_rr"):
        union.loc[union.index % 2 == 1, name] = np.nan  # wheel speeds at 50 Hz
    union.loc[union.index % 3 != 0, ["vx", "vy"]] = np.nan
    path = tmp_path / "union.csv"
    union.to_csv(path, index=False)
    with pytest.raises(InputError, match="miss"):
        from vestim.pipeline.log_estimate import estimate
        from vestim.physics.params import default_vehicle

        estimate(read_log(path), default_vehicle())
    (tmp_path / "map.toml").write_text('[log]\nlayout = "union"\n')
    log = read_log(path, load_column_map(tmp_path / "map.toml"))
    for name in REQUIRED:
        assert np.all(np.isfinite(log.columns[name])), name
    even = drive.iloc[::2]
    assert np.allclose(log.columns["omega_fl"], np.interp(log.columns["t"], even["t"], even["omega_fl"]), rtol=1e-12, atol=1e-12)
    assert np.allclose(log.columns["ax"], drive["ax"].to_numpy()[: len(log)], atol=0)


def test_column_map_timing_keys_are_validated(tmp_path):
    for text, message in (
        ('[log]\nrate = 0\n', "rate must be"), ('[log]\nlayout = "wide"\n', "layout must be"), ('[log]\nspeed = 1\n', "unknown key 'speed'"),
        ('[columns.ax]\nname = "a"\ndelay = 2.0\n', "delay must be"), ('[columns.ax]\nname = "a"\nmethod = "cubic"\n', "method must be"),
        ('log = 3\n', "log must be a table"),
    ):  # fmt: skip
        (tmp_path / "map.toml").write_text(text)
        with pytest.raises(InputError, match=message):
            load_column_map(tmp_path / "map.toml")
