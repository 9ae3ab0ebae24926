"""The EKF: Jacobians, covariance health, streaming equals batch, convergence."""

import numpy as np
import pytest

from vestim.estimators import ExtendedKalmanFilter, run_ekf
from vestim.estimators.base import Sample
from vestim.estimators.process import measure, measurement_jacobian, transition, transition_jacobian
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.pipeline.steps import scenario_rows
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp


@pytest.fixture(scope="module")
def noisy_paper():
    clean = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    return clean, scenario_rows(esp().apply(clean))


def test_jacobians_match_a_finer_difference(vehicle, noisy_paper):
    _, rows = noisy_paper
    p = kernel_parameters(vehicle)
    unit = unit_scratch()
    x = np.array([24.0, 0.4, 0.15])
    row = rows[2500]
    F = transition_jacobian(p.vehicle, p.tyre, x, row, 1e-3, unit)
    H = measurement_jacobian(p.vehicle, p.tyre, x, row, unit)
    for column, step in enumerate((1e-3, 1e-3, 1e-4)):
        shifted = x.copy()
        shifted[column] += step
        plus_f, plus_h = transition(p.vehicle, p.tyre, shifted, row, 1e-3, unit), measure(p.vehicle, p.tyre, shifted, row, unit)
        shifted[column] -= 2 * step
        minus_f, minus_h = transition(p.vehicle, p.tyre, shifted, row, 1e-3, unit), measure(p.vehicle, p.tyre, shifted, row, unit)
        assert np.allclose(F[:, column], (plus_f - minus_f) / (2 * step), rtol=1e-4, atol=1e-9)
        assert np.allclose(H[:, column], (plus_h - minus_h) / (2 * step), rtol=1e-4, atol=1e-7)


def test_streaming_ekf_equals_batch_and_covariance_stays_healthy(vehicle, noisy_paper):
    clean, rows = noisy_paper
    times = clean["t"]
    batch = run_ekf(vehicle, times[:400], rows[:400])
    streaming = ExtendedKalmanFilter(vehicle)
    for k in range(400):
        r = rows[k]
        estimate = streaming.step(Sample(times[k], r[0], r[1], r[2], *r[3:7], r[7], *r[8:12]))
        assert (estimate.vx, estimate.vy) == pytest.approx((batch.vx[k], batch.vy[k]), abs=1e-12)
        covariance = streaming.covariance
        assert np.array_equal(covariance, covariance.T) and np.all(np.linalg.eigvalsh(covariance) > 0)


@pytest.mark.parametrize("run", [run_ekf, __import__("vestim.estimators", fromlist=["run_ukf"]).run_ukf])
def test_kalman_filters_converge_on_noisy_paper(vehicle, noisy_paper, run):
    clean, rows = noisy_paper
    result = run(vehicle, clean["t"], rows, initial=(26.0, 0.3, 0.1))
    late = clean["t"] >= 2.0
    assert np.sqrt(np.mean((result.vx - clean["vx"])[late] ** 2)) < 0.05
    assert np.sqrt(np.mean((result.vy - clean["vy"])[late] ** 2)) < 0.05
