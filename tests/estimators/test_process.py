"""The Kalman filters' process and measurement models (:mod:`vestim.estimators.process`)."""

from __future__ import annotations

import numpy as np

from vestim.estimators.process import measure, measured
from vestim.layout import Z_WHEEL_SPEED
from vestim.physics.kalman_tuning import DEFAULT_TUNING
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import default_vehicle
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.scenarios import SCENARIOS


def test_the_wheel_speed_noise_covers_the_slip_bias_of_the_pseudo_measurement():
    """On `paper` with the model right, the pseudo-measurement's error at the true state is the slip velocity alone.

    It lasts for seconds at a time (braking, accelerating), so no white noise below it describes
    it: the default must be above its largest value, and is not so loose that it says nothing.
    """
    scenario = SCENARIOS["paper"]
    columns = simulate(scenario, dt=1e-3, observer=False)
    rows = scenario_rows(columns, scenario.observer_friction, scenario.observer_told_friction)
    vehicle = default_vehicle()
    parameters, unit = kernel_parameters(vehicle), unit_scratch()
    error = np.array([
        measured(parameters.vehicle, row)[Z_WHEEL_SPEED]
        - measure(parameters.vehicle, parameters.tyre, np.array([vx, vy, yaw_rate]), row, unit)[Z_WHEEL_SPEED]
        for row, vx, vy, yaw_rate in zip(rows, columns["vx"], columns["vy"], columns["yaw_rate"])
    ])  # fmt: skip
    largest = np.abs(error).max()
    assert 0.3 < np.sqrt(np.mean(error**2)) < largest  # a bias, not a rounding: the wheels slip
    assert largest < DEFAULT_TUNING.measurement[Z_WHEEL_SPEED] < 3 * largest
