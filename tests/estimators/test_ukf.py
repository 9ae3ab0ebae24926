"""Our UKF equals filterpy's UnscentedKalmanFilter on the same vehicle model and tuning."""

import numpy as np
import pytest

from vestim.estimators import UnscentedKalmanFilter, run_ukf
from vestim.estimators.base import Sample
from vestim.estimators.process import measure, measured, transition
from vestim.physics.kalman_tuning import DEFAULT_TUNING
from vestim.layout import FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.pipeline.steps import scenario_rows
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp


@pytest.fixture(scope="module")
def noisy_paper():
    columns = esp().apply(run_scenario(SCENARIOS["paper"], dt=1e-4).columns)
    return columns["t"][:1500], scenario_rows(columns)[:1500]


def test_ukf_equals_filterpy(vehicle, noisy_paper):
    kalman = pytest.importorskip("filterpy.kalman")
    times, rows = noisy_paper
    params = kernel_parameters(vehicle)
    unit = unit_scratch()
    tuning = DEFAULT_TUNING
    initial = np.array([25.0, 0.3, 0.1])

    def fx(x, dt, previous):
        return transition(params.vehicle, params.tyre, np.ascontiguousarray(x), previous, dt, unit)

    def hx(x, current):
        return measure(params.vehicle, params.tyre, np.ascontiguousarray(x), current, unit)

    points = kalman.MerweScaledSigmaPoints(3, alpha=tuning.alpha, beta=tuning.beta, kappa=tuning.kappa)
    reference = kalman.UnscentedKalmanFilter(dim_x=3, dim_z=FILTER_MEASUREMENT_SIZE, dt=1e-3, hx=hx, fx=fx, points=points)
    reference.x = initial.copy()
    reference.P = tuning.initial_covariance()
    reference.R = tuning.measurement_covariance()
    ours = run_ukf(vehicle, times, rows, tuning, initial=initial)
    worst = 0.0
    for k in range(times.size):
        dt = times[k] - times[k - 1] if k > 0 else 0.0  # the first sample: a prediction of zero length
        reference.Q = tuning.process_density() * dt
        reference.predict(dt=dt, previous=rows[k - 1] if k > 0 else rows[0])
        reference.update(measured(params.vehicle, rows[k]), current=rows[k])
        worst = max(worst, float(np.abs(np.array([ours.vx[k], ours.vy[k], ours.yaw_rate[k]]) - reference.x).max()))
    assert worst < 1e-9, worst


def test_streaming_ukf_equals_batch(vehicle, noisy_paper):
    times, rows = noisy_paper
    batch = run_ukf(vehicle, times[:300], rows[:300])
    streaming = UnscentedKalmanFilter(vehicle)
    for k in range(300):
        r = rows[k]
        estimate = streaming.step(Sample(times[k], r[0], r[1], r[2], *r[3:7], r[7], *r[8:12]))
        assert (estimate.vx, estimate.vy, estimate.yaw_rate) == pytest.approx((batch.vx[k], batch.vy[k], batch.yaw_rate[k]), abs=1e-12)
    assert np.all(np.linalg.eigvalsh(streaming.covariance) > 0)
