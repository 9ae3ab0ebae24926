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


def test_the_compiled_cycle_equals_its_numpy_form(vehicle, noisy_paper):
    """The allocation-free EKF cycle against the same cycle written with numpy's operators (kalman.ekf_predict, ekf_update)."""
    from vestim.estimators.ekf import ekf_step
    from vestim.estimators.kalman import ekf_predict, ekf_update
    from vestim.estimators.process import measured
    from vestim.physics.kalman_tuning import DEFAULT_TUNING

    _, rows = noisy_paper
    p = kernel_parameters(vehicle)
    unit = unit_scratch()
    Q_density, R = DEFAULT_TUNING.process_density(), DEFAULT_TUNING.measurement_covariance()
    rng = np.random.default_rng(5)
    for k in rng.integers(1, rows.shape[0], 40):
        x = np.array([rng.uniform(5, 35), rng.normal(0, 0.5), rng.normal(0, 0.2)])
        root = rng.normal(size=(3, 3))
        P = root @ root.T * 0.01 + 0.01 * np.eye(3)
        dt = 1e-3
        F = transition_jacobian(p.vehicle, p.tyre, x, rows[k - 1], dt, unit)
        x_ref = ekf_predict(transition(p.vehicle, p.tyre, x, rows[k - 1], dt, unit), F, P_ref := P.copy(), Q_density * dt)
        H = measurement_jacobian(p.vehicle, p.tyre, x_ref, rows[k], unit)
        x_ref = ekf_update(x_ref, P_ref, measured(p.vehicle, rows[k]), measure(p.vehicle, p.tyre, x_ref, rows[k], unit), H, R)
        x_new, P_new = x.copy(), P.copy()
        ekf_step(p.vehicle, p.tyre, Q_density, R, x_new, P_new, rows[k - 1], rows[k], dt, unit)
        assert np.allclose(x_new, x_ref, rtol=1e-12, atol=1e-12)
        assert np.allclose(P_new, P_ref, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("name", ["ekf", "ukf"])
def test_the_initial_state_given_is_not_changed(vehicle, noisy_paper, name):
    from vestim.estimators import get

    clean, rows = noisy_paper
    initial = np.array([26.0, 0.3, 0.1])
    get(name).run(vehicle, clean["t"][:200], rows[:200], None, initial)
    assert list(initial) == [26.0, 0.3, 0.1]
