"""The Kalman filters' process and measurement models (:mod:`vestim.estimators.process`)."""

from __future__ import annotations

import numpy as np
import pytest

from vestim.estimators import run_ekf, run_ukf
from vestim.estimators.process import measure, measured
from vestim.estimators.references import open_loop_reference
from vestim.layout import M_MU, WHEEL_COUNT, Z_WHEEL_SPEED
from vestim.physics.kalman_tuning import DEFAULT_TUNING, FILTER_KEYS
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import default_vehicle
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.scenarios import SCENARIOS


@pytest.fixture(scope="module")
def paper_truth():
    """`paper` simulated at 1 kHz without its observer, and its measurement rows (the friction told right)."""
    scenario = SCENARIOS["paper"]
    columns = simulate(scenario, dt=1e-3, observer=False)
    return columns, scenario_rows(columns, scenario.observer_friction, scenario.observer_told_friction)


def test_the_wheel_speed_noise_covers_the_slip_bias_of_the_pseudo_measurement(paper_truth):
    """On `paper` with the model right, the pseudo-measurement's error at the true state is the slip velocity alone.

    It lasts for seconds at a time (braking, accelerating: above 0.5 m/s for 6.6 s at a stretch),
    so no white noise below it describes it: the default must be above its largest value, and is
    not so loose that it says nothing.
    """
    columns, rows = paper_truth
    parameters, unit = kernel_parameters(default_vehicle()), unit_scratch()
    error = np.array([
        measured(parameters.vehicle, row)[Z_WHEEL_SPEED]
        - measure(parameters.vehicle, parameters.tyre, np.array([vx, vy, yaw_rate]), row, unit)[Z_WHEEL_SPEED]
        for row, vx, vy, yaw_rate in zip(rows, columns["vx"], columns["vy"], columns["yaw_rate"])
    ])  # fmt: skip
    largest = np.abs(error).max()
    assert np.sqrt(np.mean(error**2)) > 0.3  # the wheels slip: not a rounding
    above = np.concatenate(([0], (np.abs(error) > 0.5).astype(int), [0]))
    edges = np.flatnonzero(np.diff(above))  # starts and ends of the stretches above 0.5 m/s
    assert np.max(edges[1::2] - edges[::2]) * 1e-3 > 1.0  # one lasts more than a second: a bias, not a noise
    wheel_speed_noise = DEFAULT_TUNING.measurement[FILTER_KEYS["measurement_wheel_speed"][1]]
    assert largest < wheel_speed_noise < 3 * largest


def test_without_measurements_the_kalman_velocities_are_the_accelerations_integrated(paper_truth):
    """The filters' process takes vx, vy from the measured ax, ay and yaw rate, not from the model's forces.

    With the measurements given next to no weight, the EKF's and the UKF's vx, vy are the
    open-loop integral of ax, ay (:func:`~vestim.estimators.references.open_loop_reference`,
    written apart from the filters), whatever the model: here the friction is told 30% low,
    which would move a prediction from the model's forces (linear in the friction) by 30% of F / m.
    """
    columns, all_rows = paper_truth
    rows = all_rows[:3000].copy()
    rows[:, M_MU : M_MU + WHEEL_COUNT] *= 0.7  # the friction told 30% low
    times = columns["t"][:3000]
    vehicle = default_vehicle()
    deaf = DEFAULT_TUNING.replace(measurement=(1e9, 1e9, 1e9, 1e9))
    initial = np.array([columns["vx"][0], columns["vy"][0], columns["yaw_rate"][0]])
    integral = open_loop_reference(vehicle, times, rows, initial)
    assert np.ptp(integral.vy) > 0.3  # the lane change moves vy: the comparison says something
    for run in (run_ekf, run_ukf):
        result = run(vehicle, times, rows, deaf, initial)
        assert np.max(np.abs(result.vx - integral.vx)) < 1e-6
        assert np.max(np.abs(result.vy - integral.vy)) < 1e-6
