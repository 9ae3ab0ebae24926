"""The sliding mode observer: batch, streaming and the simulation loop agree; it converges."""

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.estimators import Sample, SlidingModeObserver, run_smo
from vestim.estimators.smo_equations import approximate_sign, gains_array, smo_rates
from vestim.layout import STD_COLUMNS, FRICTION_COLUMNS, M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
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
    assert list(frame.columns) == ["t", "vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", *STD_COLUMNS, "status", *FRICTION_COLUMNS]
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
    exact = smo_rates(p.vehicle, p.tyre, gains, speed, 0.0, 0.0, row, 1e-3, unit)
    assert exact == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    high_vx = smo_rates(p.vehicle, p.tyre, gains, speed + 1, 0.0, 0.0, row, 1e-3, unit)
    high_vy = smo_rates(p.vehicle, p.tyre, gains, speed, 0.5, 0.0, row, 1e-3, unit)
    high_r = smo_rates(p.vehicle, p.tyre, gains, speed, 0.0, 0.2, row, 1e-3, unit)
    assert high_vx[0] < 0 and high_vy[1] < 0 and high_r[2] < 0
    compiled = smo_rates(p.vehicle, p.tyre, gains, speed + 1, 0.3, 0.1, row, 1e-3, unit)
    python = smo_rates.py_func(p.vehicle, p.tyre, gains, speed + 1, 0.3, 0.1, row, 1e-3, unit)
    assert np.allclose(compiled, python, rtol=1e-12, atol=1e-12)


def test_approximate_sign_is_eq_50():
    assert approximate_sign(3.0, 1.0) == 0.75
    assert approximate_sign(-3.0, 1.0) == -0.75
    assert approximate_sign.py_func(2.0, 2.0) == approximate_sign(2.0, 2.0) == 0.5


def _chatter(values, rate):
    """RMS of a signal less its 0.1 s moving mean (what a limit cycle at the sample rate adds)."""
    window = max(3, int(round(0.1 * rate)))
    mean = np.convolve(values, np.ones(window) / window, mode="same")
    inner = slice(window, values.size - window)
    return float(np.sqrt(np.mean((values - mean)[inner] ** 2)))


@pytest.mark.parametrize("rate", (50.0, 100.0, 200.0, 1000.0))
def test_no_limit_cycle_at_any_log_rate(paper_log, vehicle, rate):
    """The paper's gains on a log at 50-1000 Hz with ESP noise: the yaw-rate estimate chatters no more than the gyro.

    Before the boundary layers followed the sample period the SMO's yaw rate chattered at
    2.6-3.5 times the gyro's own at 100 Hz and 8 times at 50 Hz (a limit cycle of about
    k_r dt / 2 - eta_yaw); its vx was 4-8 times the 1 kHz error at 50 Hz.
    """
    from vestim.estimators import get
    from vestim.io.logs import Log
    from vestim.pipeline.rows import measurement_rows
    from vestim.simulation.sensors import esp

    every = int(round(1000.0 / rate))
    frame = paper_log.iloc[::every]
    columns = esp(seed=4).apply({name: frame[name].to_numpy() for name in frame.columns})
    log = Log.from_pandas(frame.assign(**{name: columns[name] for name in columns}))
    rows, _ = measurement_rows(log.columns, "paper", nominal_mu=vehicle.nominal_mu)
    result = get("smo").run(vehicle, log.columns["t"], rows)
    late = log.columns["t"] >= 2.0
    assert _chatter(result.yaw_rate[late], rate) <= 1.5 * _chatter(log.columns["yaw_rate"][late], rate)
    vx_error = float(np.sqrt(np.mean((result.vx - log.columns["vx"])[late] ** 2)))
    assert vx_error <= 0.05, vx_error


def test_boundary_layers_follow_the_step_and_stand_at_1khz(vehicle):
    """At 1 kHz and road speeds the paper's layers stand; at 100 Hz they widen to k dt J / STEP_SHARE; compiled equals py_func."""
    from vestim.estimators.smo_equations import STEP_SHARE, rate_boundary_layers

    p = kernel_parameters(vehicle)
    gains = gains_array(DEFAULT_GAINS)
    row = np.zeros(MEASUREMENT_SIZE)
    row[M_MU : M_MU + 4] = 1.0
    assert rate_boundary_layers(p.vehicle, p.tyre, gains, 20.0, row, 1e-3) == (DEFAULT_GAINS.eta_force, DEFAULT_GAINS.eta_force, DEFAULT_GAINS.eta_yaw)
    eta_x, eta_y, eta_yaw = rate_boundary_layers(p.vehicle, p.tyre, gains, 20.0, row, 1e-2)
    assert eta_yaw == pytest.approx(DEFAULT_GAINS.k_r * 1e-2 / STEP_SHARE)
    assert eta_x > DEFAULT_GAINS.eta_force and eta_y > DEFAULT_GAINS.eta_force
    # the layer halves when the speed doubles (the force's sensitivity to the velocity is stiffness / speed)
    slower = rate_boundary_layers(p.vehicle, p.tyre, gains, 10.0, row, 1e-2)
    assert slower[1] == pytest.approx(2 * eta_y, rel=1e-12)
    for speed, dt in ((20.0, 1e-2), (0.1, 1e-3), (-15.0, 0.02)):
        assert rate_boundary_layers(p.vehicle, p.tyre, gains, speed, row, dt) == pytest.approx(
            rate_boundary_layers.py_func(p.vehicle, p.tyre, gains, speed, row, dt), rel=1e-15
        )


def test_a_file_whose_gains_would_limit_cycle_gets_one_warning_line(capsys, tmp_path, paper_log):
    """`vestim estimate` on a 100 Hz log with the shipped [observer] (eta_yaw 0.01 rad/s, k_r 5): one line naming the gain and the rate."""
    from conftest import run_cli

    from vestim.physics.params import default_vehicle_text

    (tmp_path / "car.toml").write_text(default_vehicle_text())
    paper_log.iloc[::10].to_csv(tmp_path / "drive.csv", index=False)
    code, out, err = run_cli(capsys, "estimate", tmp_path / "drive.csv", "--vehicle", tmp_path / "car.toml", "--out", tmp_path / "e.csv")
    assert code == 0, err
    lines = [line for line in err.splitlines() if "limit-cycle" in line]
    assert len(lines) == 1 and "eta_yaw = 0.01 rad/s" in lines[0] and "k_r = 5" in lines[0] and "100 Hz" in lines[0], err
    paper_log.to_csv(tmp_path / "fast.csv", index=False)  # at 1 kHz the same gains are fine
    code, out, err = run_cli(capsys, "estimate", tmp_path / "fast.csv", "--vehicle", tmp_path / "car.toml", "--out", tmp_path / "f.csv")
    assert code == 0 and "limit-cycle" not in err, err


def test_the_gain_layout_names_the_gains_fields_in_order():
    """GAIN_LAYOUT (the kernel's gains array, the C names) is ObserverGains's fields in their order, so gains_array keeps each gain's place."""
    from dataclasses import fields

    from vestim.estimators.smo_equations import GAIN_LAYOUT, gains_array
    from vestim.physics.params import ObserverGains

    assert tuple(name for name, _, _ in GAIN_LAYOUT) == tuple(item.name for item in fields(ObserverGains))
    gains = ObserverGains(k_vx=1.0, k_vy=2.0, k_r=3.0, eta_force=4.0, eta_yaw=5.0)
    assert gains_array(gains).tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]
