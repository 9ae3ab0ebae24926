"""Sensor offsets learnt online: found where the drive makes them observable, left alone where it does not, bounded, causal."""

import dataclasses

import numpy as np
import pytest
from conftest import custom_scenario
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.errors import ParameterError
from vestim.estimators import get
from vestim.estimators.base import Sample, default_initial
from vestim.estimators.offsets import (
    O_OFFSET,
    OFFSET_COUNT,
    SIGNAL_COUNT,
    OffsetCompensated,
    OffsetCompensator,
    initial_offset_state,
    offset_parameters,
    offset_step,
    understeer_gradient,
)
from vestim.estimators.smo import SlidingModeObserver
from vestim.layout import M_AX, M_AY, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_FIELDS, MEASUREMENT_SIZE
from vestim.physics.offsets import DEFAULT_OFFSETS, OFFSET_CHANNELS, OffsetTracking
from vestim.pipeline.steps import estimate_scenario, scenario_rows, sense
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import SensorModel, esp

BIAS = {"ay": 0.3, "steer": 0.02}  # the case: an ay bias and a steering offset


@pytest.fixture(scope="module")
def paper_run(vehicle):
    return run_scenario(SCENARIOS["paper"], vehicle, dt=1e-4).columns


def _vy_rmse(result, columns, t_from=2.0):
    late = columns["t"] >= t_from
    return float(np.sqrt(np.mean((result.vy - columns["vy"])[late] ** 2)))


def _offset_at(result, columns, time):
    return result.offsets[np.searchsorted(columns["t"], time)]


@pytest.mark.parametrize("name", ["smo", "ekf", "ukf"])
def test_an_ay_bias_and_a_steering_offset_are_found_and_removed(vehicle, paper_run, name):
    """`paper` through a sensor file with ay + 0.3 m/s^2 and steer + 0.02 rad: within 20% by t = 10 s, vy <= 0.05 m/s."""
    sensors = SensorModel(bias=BIAS)
    estimator, scenario = get(name), SCENARIOS["paper"]
    first = default_initial(scenario_rows(sense(paper_run, sensors), 1.0)[:1], vehicle.wheel_radius)  # the EKF diverges from the paper's initial error
    told, _ = estimate_scenario(estimator, scenario, vehicle, paper_run, sensors, initial=first)
    learnt, _ = estimate_scenario(estimator, scenario, vehicle, paper_run, sensors, initial=first, offsets=DEFAULT_OFFSETS)
    assert told.offsets is None and learnt.offsets.shape == (paper_run["t"].size, OFFSET_COUNT)
    at_ten = dict(zip(OFFSET_CHANNELS, _offset_at(learnt, paper_run, 10.0)))
    for channel, truth in BIAS.items():
        assert at_ten[channel] == pytest.approx(truth, rel=0.2)
    assert abs(at_ten["ax"]) < 0.02 and abs(at_ten["yaw_rate"]) < 1e-3  # no bias there: none found
    assert _vy_rmse(told, paper_run) > 0.1  # the biases spoil the estimate ...
    assert _vy_rmse(learnt, paper_run) <= 0.05  # ... and removing them mends it


def test_a_right_sensor_is_not_spoiled(vehicle, paper_run):
    """No bias: the offsets learnt on `paper` stay small and the SMO's vy stays within 1e-3 m/s."""
    result, _ = estimate_scenario(get("smo"), SCENARIOS["paper"], vehicle, paper_run, offsets=DEFAULT_OFFSETS)
    assert np.abs(result.offsets).max(axis=0) == pytest.approx(np.zeros(OFFSET_COUNT), abs=0.01)
    assert _vy_rmse(result, paper_run) <= 1e-3


def test_a_straight_drive_with_esp_noise_moves_them_little(vehicle):
    scenario = custom_scenario("straight", 60.0, truth_initial=(25.0, 0.0, 0.0))
    columns = run_scenario(scenario, vehicle, dt=1e-3).columns
    rows = scenario_rows(sense(columns, esp(seed=3)), 1.0)
    offsets = OffsetCompensator(vehicle).compensate(columns["t"], rows)
    worst = np.abs(offsets).max(axis=0)
    assert worst[0] < 0.05 and worst[1] < 0.05 and worst[2] < 0.003 and worst[3] < 0.002  # ax, ay [m/s^2], yaw rate [rad/s], steer [rad]


def test_at_standstill_the_accelerometers_and_the_gyro_read_their_offsets(vehicle):
    """A minute at rest; the yaw-rate bias, whose pseudo-measurement noise is set for the wheel speeds', is 98% there (its prior pulls it to 0)."""
    t = np.arange(0.0, 60.0, 0.01)
    rows = np.zeros((t.size, MEASUREMENT_SIZE))
    rows[:, M_AX], rows[:, M_AY], rows[:, M_YAW_RATE] = 0.4, -0.2, 0.01  # a car at rest on a 4% slope, a biased gyro
    rows[:, MEASUREMENT_FIELDS.index("mu_fl") :] = 1.0
    offsets = OffsetCompensator(vehicle).compensate(t, rows)
    assert offsets[-1, :3] == pytest.approx([0.4, -0.2, 0.01], rel=0.02)
    assert offsets[-1, 3] == 0.0  # the steering offset is not observable at rest
    assert np.abs(rows[-100:, [M_AX, M_AY, M_YAW_RATE]]).max() < 0.01  # and the rows come out corrected


def test_chunks_and_samples_give_the_whole_log_and_the_rows_are_corrected(vehicle, paper_run):
    rows = scenario_rows(sense(paper_run, SensorModel(bias=BIAS)), 1.0)
    whole_rows = rows.copy()
    whole = OffsetCompensator(vehicle).compensate(paper_run["t"], whole_rows)
    chunked_rows, compensator = rows.copy(), OffsetCompensator(vehicle)
    chunked = np.vstack([compensator.compensate(paper_run["t"][i : i + 777], chunked_rows[i : i + 777]) for i in range(0, rows.shape[0], 777)])
    assert np.array_equal(chunked, whole) and np.array_equal(chunked_rows, whole_rows)
    for column, index in ((M_AY, 1), (M_STEER, 3)):
        assert np.array_equal(whole_rows[:, column], rows[:, column] - whole[:, index])


def test_the_compiled_step_equals_its_python_source(vehicle, paper_run):
    rows = scenario_rows(sense(paper_run, esp(seed=1)), 1.0)[::10]
    t = paper_run["t"][::10]
    parameters = offset_parameters(vehicle, DEFAULT_OFFSETS)
    compiled, python = initial_offset_state(parameters), initial_offset_state(parameters)
    signals = np.empty(SIGNAL_COUNT)
    for sample in range(t.size):
        assert offset_step(parameters, compiled, t[sample], rows[sample], signals) == offset_step.py_func(parameters, python, t[sample], rows[sample], signals)
    np.testing.assert_allclose(compiled, python, rtol=1e-12, atol=1e-15)


def test_streaming_equals_the_batch_pipeline(vehicle, paper_run):
    sensors = SensorModel(bias=BIAS)
    batch, sensed = estimate_scenario(get("smo"), SCENARIOS["paper"], vehicle, paper_run, sensors, offsets=DEFAULT_OFFSETS)
    streaming = OffsetCompensated(SlidingModeObserver(vehicle, initial=SCENARIOS["paper"].observer_initial), vehicle)
    rows = scenario_rows(sensed, 1.0)
    estimates = []
    for index, row in enumerate(rows):
        sample = Sample(paper_run["t"][index], *row)
        estimates.append(streaming.step(sample))
    assert np.allclose([e.vy for e in estimates], batch.vy, rtol=0, atol=1e-12)
    assert np.allclose([e.offsets for e in estimates], batch.offsets, rtol=0, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-50, 50), st.floats(-2, 2), st.floats(0, 300)), min_size=5, max_size=60))
def test_offsets_never_leave_their_bounds(vehicle, samples):
    tracking = DEFAULT_OFFSETS.replace(settle_time=0.001, min_speed=0.5, still_speed=0.2)
    t = np.arange(len(samples)) * 0.01
    rows = np.zeros((len(samples), MEASUREMENT_SIZE))
    for index, (ax, ay, yaw_rate, steer, omega) in enumerate(samples):
        rows[index, [M_AX, M_AY, M_YAW_RATE, M_STEER]] = ax, ay, yaw_rate, steer
        rows[index, M_OMEGA : M_OMEGA + 4] = omega
    offsets = OffsetCompensator(vehicle, tracking).compensate(t, rows)
    assert np.all(np.abs(offsets) <= np.array(tracking.per_offset("bound")))


def test_a_non_finite_sample_changes_nothing(vehicle):
    parameters = offset_parameters(vehicle, DEFAULT_OFFSETS)
    state = initial_offset_state(parameters)
    state[O_OFFSET] = 0.1
    before = state.copy()
    row = np.zeros(MEASUREMENT_SIZE)
    for column in (M_AX, M_AY, M_YAW_RATE, M_STEER, M_OMEGA):
        broken = row.copy()
        broken[column] = np.nan
        assert not offset_step(parameters, state, 1.0, broken, np.empty(SIGNAL_COUNT))
        assert np.array_equal(state, before)


def test_understeer_gradient_of_a_car_with_a_weaker_front_axle_is_positive(vehicle):
    assert understeer_gradient(vehicle) == pytest.approx(0.0, abs=1e-12)  # the default car: one curve, static loads: neutral
    softer = vehicle.replace(tyre_front=dataclasses.replace(vehicle.tyre_front, lateral=vehicle.tyre_front.lateral.scaled(0.8)))
    assert understeer_gradient(softer) > 0.0


@pytest.mark.parametrize("changes, key", [({"ay_bound": 0.0}, "offsets.ay_bound"), ({"settle_time": float("nan")}, "offsets.settle_time"),
                                          ({"still_speed": 6.0}, "offsets.still_speed")])  # fmt: skip
def test_bad_settings_are_refused_naming_the_key(changes, key):
    with pytest.raises(ParameterError, match=key):
        OffsetTracking(**changes)


def test_a_non_finite_time_is_skipped_and_learning_goes_on(vehicle, paper_run):
    rows = scenario_rows(sense(paper_run, SensorModel(bias=BIAS)), 1.0)
    t = paper_run["t"].copy()
    clean = OffsetCompensator(vehicle).compensate(t, rows.copy())
    t_broken = t.copy()
    t_broken[0] = np.nan  # the very first sample
    broken = OffsetCompensator(vehicle).compensate(t_broken, rows.copy())
    assert broken[-1] == pytest.approx(clean[-1], rel=1e-3, abs=1e-6)


def test_arrays_of_the_wrong_shape_are_refused(vehicle):
    compensator = OffsetCompensator(vehicle)
    t = np.arange(10) * 0.01
    with pytest.raises(ValueError, match="rows must be"):
        compensator.compensate(t, np.zeros((5, MEASUREMENT_SIZE)))
    with pytest.raises(ValueError, match="rows must be"):
        compensator.compensate(t, np.zeros((10, 5)))
    with pytest.raises(ValueError, match="offsets must be"):
        compensator.compensate(t, np.zeros((10, MEASUREMENT_SIZE)), np.zeros((10, 3)))
