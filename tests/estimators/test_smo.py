"""The sliding mode observer: batch, streaming and the simulation loop agree; it converges."""

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.estimators import Sample, SlidingModeObserver, run_smo
from vestim.estimators.smo_equations import approximate_sign, gains_array, smo_rates
from vestim.layout import FRICTION_COLUMNS, M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import DEFAULT_GAINS
from vestim.pipeline.steps import scenario_rows
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

WHEELS = ("fl", "fr", "rl", "rr")


def measurements_from(columns, friction=1.0):
    return scenario_rows(columns, friction)


@pytest.fixture(scope="module")
def paper_at_1khz():
    return run_scenario(SCENARIOS["paper-mu"], dt=1e-4, observer_rate=1000.0)


def test_batch_on_recorded_sensors_equals_the_simulation_loop(paper_at_1khz):
    """The observer fed the 1 kHz sensor log afterwards gives what it gave inside the loop."""
    c = paper_at_1khz.columns
    scenario = SCENARIOS["paper-mu"]
    result = run_smo(scenario.observer_vehicle(__import__("vestim").default_vehicle()), c["t"], measurements_from(c, scenario.observer_friction), scenario.gains, initial=scenario.observer_initial)
    assert np.allclose(result.vx, c["vx_hat"], rtol=0, atol=1e-9)
    assert np.allclose(result.vy, c["vy_hat"], rtol=0, atol=1e-9)
    assert np.allclose(result.yaw_rate, c["yaw_rate_hat"], rtol=0, atol=1e-9)


def test_streaming_equals_batch(paper_at_1khz, vehicle):
    c = paper_at_1khz.columns
    rows = measurements_from(c)[:3000]
    times = c["t"][:3000]
    batch = run_smo(vehicle, times, rows, DEFAULT_GAINS, initial=(22.0, 0.3, 0.1))
    observer = SlidingModeObserver(vehicle, DEFAULT_GAINS, initial=(22.0, 0.3, 0.1))
    for k in range(times.size):
        row = rows[k]
        sample = Sample(times[k], row[M_AX], row[M_AY], row[M_YAW_RATE], *row[M_OMEGA : M_OMEGA + 4], row[M_STEER], *row[M_MU : M_MU + 4])
        estimate = observer.step(sample)
        assert estimate.t == times[k]
        assert (estimate.vx, estimate.vy, estimate.yaw_rate) == (batch.vx[k], batch.vy[k], batch.yaw_rate[k])
    frame = batch.to_pandas()
    assert list(frame.columns) == ["t", "vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", "status", *FRICTION_COLUMNS]
    assert np.allclose(frame["beta_hat"], np.arctan2(batch.vy, batch.vx))


def test_irregular_sampling_uses_each_step(paper_at_1khz, vehicle):
    c = paper_at_1khz.columns
    keep = np.sort(np.random.default_rng(3).choice(np.arange(1, 6000), 3000, replace=False))
    keep = np.concatenate(([0], keep))
    result = run_smo(vehicle, c["t"][keep], measurements_from(c)[keep], initial=(22.0, 0.3, 0.1))
    late = c["t"][keep] > 2.0
    assert np.abs(result.vx[late] - c["vx"][keep][late]).max() < 0.05
    assert np.abs(result.vy[late] - c["vy"][keep][late]).max() < 0.05


def test_default_initial_state_comes_from_the_log(vehicle):
    sample = Sample(0.0, 0.0, 0.0, 0.12, 80.0, 81.0, 79.0, 80.0, 0.0)
    estimate = SlidingModeObserver(vehicle).step(sample)
    assert estimate.vx == pytest.approx(80.0 * vehicle.wheel_radius)
    assert estimate.vy == 0.0 and estimate.yaw_rate == 0.12


def test_streaming_rejects_time_going_backwards(vehicle):
    observer = SlidingModeObserver(vehicle)
    observer.step(Sample(1.0, 0.0, 0.0, 0.0, 80.0, 80.0, 80.0, 80.0, 0.0))
    with pytest.raises(ValueError, match="not after"):
        observer.step(Sample(1.0, 0.0, 0.0, 0.0, 80.0, 80.0, 80.0, 80.0, 0.0))


def test_bad_initial_state_is_an_input_error(vehicle):
    with pytest.raises(InputError, match="three finite numbers"):
        SlidingModeObserver(vehicle, initial=(1.0, 2.0))


def test_observer_converges_from_the_paper_initial_error():
    metrics = run_scenario(SCENARIOS["paper"], dt=1e-4).metrics()
    for name, band in (("vx", 0.1), ("vy", 0.05), ("yaw_rate", 0.01)):
        assert metrics["convergence_time"][name] is not None and metrics["convergence_time"][name] < 2.0
        assert metrics["max_abs_error"][name] < band


def test_corrections_push_towards_the_truth(vehicle):
    """Overestimating vx lowers its rate; overestimating vy lowers its rate; r_hat follows r."""
    p = kernel_parameters(vehicle)
    gains = gains_array(DEFAULT_GAINS)
    unit = unit_scratch()
    speed = 20.0
    row = np.zeros(MEASUREMENT_SIZE)
    row[M_OMEGA : M_OMEGA + 4] = speed / vehicle.wheel_radius
    row[M_MU : M_MU + 4] = 1.0
    exact = smo_rates(p.vehicle, p.tyre, gains, speed, 0.0, 0.0, row, unit)
    assert exact == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    high_vx = smo_rates(p.vehicle, p.tyre, gains, speed + 1, 0.0, 0.0, row, unit)
    high_vy = smo_rates(p.vehicle, p.tyre, gains, speed, 0.5, 0.0, row, unit)
    high_r = smo_rates(p.vehicle, p.tyre, gains, speed, 0.0, 0.2, row, unit)
    assert high_vx[0] < 0 and high_vy[1] < 0 and high_r[2] < 0
    compiled = smo_rates(p.vehicle, p.tyre, gains, speed + 1, 0.3, 0.1, row, unit)
    python = smo_rates.py_func(p.vehicle, p.tyre, gains, speed + 1, 0.3, 0.1, row, unit)
    assert np.allclose(compiled, python, rtol=1e-12, atol=1e-12)


def test_approximate_sign_is_eq_50():
    assert approximate_sign(3.0, 1.0) == 0.75
    assert approximate_sign(-3.0, 1.0) == -0.75
    assert approximate_sign.py_func(2.0, 2.0) == approximate_sign(2.0, 2.0) == 0.5
