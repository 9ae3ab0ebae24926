"""The estimators' guard: no NaN or inf out, bounded states, a status that says what happened."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.estimators import ExtendedKalmanFilter, Sample, SlidingModeObserver, UnscentedKalmanFilter, get, names
from vestim.estimators.ekf import ekf_workspace, guarded_ekf_step
from vestim.estimators.guard import (
    VX_BOUND,
    VY_BOUND,
    YAW_RATE_BOUND,
    flag_label,
    guard_estimate,
    guard_state,
    is_positive_definite,
    plausible,
)
from vestim.physics.kalman_tuning import DEFAULT_TUNING
from vestim.layout import E_VX, E_VY, E_YAW_RATE, M_AX, M_AY, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.pipeline.steps import scenario_rows
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS


@pytest.fixture(scope="module")
def drive():
    columns = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    return columns["t"][:3000], scenario_rows(columns)[:3000]


def _row(omega=80.0):
    row = np.zeros(MEASUREMENT_SIZE)
    row[M_OMEGA : M_OMEGA + 4] = omega
    row[8:12] = 1.0
    return row


def test_a_nan_estimate_restarts_from_the_measurement():
    row = _row(80.0)
    row[M_YAW_RATE] = 0.2
    estimate = np.array([np.nan, 1.0, 0.0])
    flags = guard_estimate(estimate, row, 0.31)
    assert flag_label(flags) == "reset"
    assert estimate.tolist() == pytest.approx([80.0 * 0.31, 0.0, 0.2])


def test_an_estimate_beyond_the_bounds_is_clamped():
    estimate = np.array([1e6, -50.0, 7.0])
    assert flag_label(guard_estimate(estimate, _row(), 0.31)) == "clamped"
    assert estimate.tolist() == [VX_BOUND, -VY_BOUND, YAW_RATE_BOUND]
    infinite = np.array([1e6, -np.inf, 7.0])  # any non-finite entry restarts the whole estimate
    assert flag_label(guard_estimate(infinite, _row(), 0.31)) == "reset"
    assert infinite.tolist() == pytest.approx([80.0 * 0.31, 0.0, 0.0])
    huge = _row(1e306)  # a restart from an overflowing measurement still ends on the bounds
    assert flag_label(guard_estimate(np.array([np.nan, 0.0, 0.0]), huge, 0.31)) == "reset+clamped"
    inside = np.array([20.0, 0.5, 0.1])
    assert guard_estimate(inside, _row(), 0.31) == 0 and inside.tolist() == [20.0, 0.5, 0.1]


@pytest.mark.parametrize("values", [(20.0, 0.5, 0.1), (1e6, -50.0, 7.0), (np.nan, 1.0, 0.0), (1e6, -np.inf, 7.0), (-0.0, 30.0, -5.0)])
@pytest.mark.parametrize("yaw_rate", [0.2, np.nan])
def test_the_guard_on_three_numbers_is_the_guard_on_the_array(values, yaw_rate):
    """The observer's steps carry the estimate as numbers (guard_state), the filters as an array (guard_estimate)."""
    row = _row(80.0)
    row[M_YAW_RATE] = yaw_rate
    estimate = np.array(values)
    flags = guard_estimate(estimate, row, 0.31)
    *guarded, state_flags = guard_state(*values, row, 0.31)
    assert state_flags == flags
    assert np.array_equal(np.array(guarded), estimate) and np.isfinite(guarded).all()


def test_implausible_measurements_are_not_plausible():
    assert plausible(_row())
    for column, value in ((M_AX, 60.0), (M_AY, -1e300), (M_YAW_RATE, 6.0), (M_STEER, 2.0), (M_OMEGA, 3000.0), (8, -0.1), (M_AX, math.nan), (M_OMEGA + 2, math.inf)):
        row = _row()
        row[column] = value
        assert not plausible(row), (column, value)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.floats(-3, 3), min_size=9, max_size=9))
def test_positive_definite_agrees_with_the_eigenvalues(entries):
    matrix = np.array(entries).reshape(3, 3)
    symmetric = matrix @ matrix.T + np.diag(entries[:3])  # sometimes indefinite
    expected = bool(np.linalg.eigvalsh(symmetric).min() > 1e-9 * max(1.0, np.abs(symmetric).max()))
    if abs(np.linalg.eigvalsh(symmetric).min()) > 1e-6:  # away from the boundary, where rounding decides
        assert is_positive_definite(symmetric) == expected
    assert is_positive_definite(symmetric) == is_positive_definite.py_func(symmetric)


def test_a_broken_covariance_restarts_from_the_initial_one(vehicle, drive):
    times, rows = drive
    p = kernel_parameters(vehicle)
    P0 = DEFAULT_TUNING.initial_covariance()
    P = np.full((3, 3), np.nan)
    x = np.array([27.78, 0.0, 0.0])
    x, flags = guarded_ekf_step(
        p.vehicle, p.tyre, DEFAULT_TUNING.process_density(), DEFAULT_TUNING.measurement_covariance(), ekf_workspace(),
        x, P, P0, rows[0], rows[1], times[1] - times[0], unit_scratch(),
    )  # fmt: skip
    assert flag_label(flags) == "covariance-reset"
    assert np.isfinite(x).all() and is_positive_definite(P)


@pytest.mark.parametrize("name", list(names("estimator")))
def test_hostile_samples_are_skipped_and_nothing_non_finite_comes_out(vehicle, drive, name):
    times, rows = drive
    rows = rows.copy()
    rows[500:600, M_AX] = np.nan
    rows[1000, M_OMEGA] = np.inf
    rows[1500, M_AY] = 1e300
    rows[2000, M_YAW_RATE] = -1e200
    result = get(name).run(vehicle, times, rows)
    assert np.isfinite(result.vx).all() and np.isfinite(result.vy).all() and np.isfinite(result.yaw_rate).all()
    counts = result.status.value_counts()
    assert counts["skipped"] == 103 and counts["ok"] == times.size - 103
    clean = get(name).run(vehicle, times, scenario_rows({"t": times, **_columns(drive[1])}))
    assert np.abs(result.vx - clean.vx).max() < 0.5  # held through 0.1 s of missing ax: close to the clean run


def _columns(rows):
    from vestim.layout import WHEELS

    columns = {"ax": rows[:, M_AX], "ay": rows[:, M_AY], "yaw_rate": rows[:, M_YAW_RATE], "steer": rows[:, M_STEER]}
    for index, wheel in enumerate(WHEELS):
        columns[f"omega_{wheel}"] = rows[:, M_OMEGA + index]
        columns[f"mu_{wheel}"] = rows[:, 8 + index]
    return columns


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-100, 100)), min_size=12, max_size=12), st.sampled_from(list(names("estimator"))))
def test_any_row_in_the_middle_of_a_drive_leaves_the_outputs_finite(vehicle, drive, values, name):
    times, rows = drive
    times, rows = times[:200], rows[:200].copy()
    rows[100] = values
    result = get(name).run(vehicle, times, rows)
    for state in (result.vx, result.vy, result.yaw_rate):
        assert np.isfinite(state).all()
    assert np.all(np.abs(result.vx) <= VX_BOUND) and np.all(np.abs(result.vy) <= VY_BOUND) and np.all(np.abs(result.yaw_rate) <= YAW_RATE_BOUND)


@pytest.mark.parametrize("make", [SlidingModeObserver, ExtendedKalmanFilter, UnscentedKalmanFilter])
def test_streaming_estimators_skip_bad_samples_and_report_it(vehicle, drive, make):
    times, rows = drive
    estimator = make(vehicle)
    statuses = []
    for k in range(300):
        row = rows[k].copy()
        if 100 <= k < 110:
            row[M_AY] = np.nan
        values = dict(zip(("ax", "ay", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer", "mu_fl", "mu_fr", "mu_rl", "mu_rr"), row))
        estimate = estimator.step(Sample(t=float(times[k]), **values))
        assert np.isfinite([estimate.vx, estimate.vy, estimate.yaw_rate]).all()
        statuses.append(estimate.status)
    assert statuses.count("skipped") == 10 and statuses.count("ok") == 290
    assert set(statuses[100:110]) == {"skipped"}
    with pytest.raises(ValueError, match="not after"):
        estimator.step(Sample(t=float(times[0]), **values))


def test_batch_times_must_increase(vehicle, drive):
    times, rows = drive
    for bad in (times[::-1], np.where(np.arange(times.size) == 5, np.nan, times)):
        with pytest.raises(ValueError, match="strictly increasing"):
            get("smo").run(vehicle, bad, rows)


def test_flag_labels_are_joined():
    assert flag_label(0) == "ok"
    assert flag_label(1 | 4) == "skipped+clamped"
    assert E_VX == 0 and E_VY == 1 and E_YAW_RATE == 2
