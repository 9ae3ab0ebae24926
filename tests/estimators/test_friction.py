"""The online friction estimate (vestim.estimators.friction) beside the SMO, the EKF and the UKF.

Physics and honesty: it converges on the truth when the yaw moment excites it, stays put
when nothing does, never leaves its bounds, restarts cleanly; streaming equals batch; a
right model is not spoiled.  Targets from the issue, measured on the simulated truth.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.constants import GRAVITY
from vestim.errors import InputError, ParameterError
from vestim.estimators import get
from vestim.estimators.base import Sample
from vestim.estimators.friction import (
    F_ACCELERATION_FILTERED,
    F_INFORMATION,
    F_SCALE,
    F_STATUS,
    FRICTION_ADAPTING,
    FRICTION_FROZEN,
    adapt_friction,
    initial_friction_state,
    settings_array,
)
from vestim.estimators.registry import Estimator, registered
from vestim.estimators.smo_equations import gains_array, guarded_adaptive_smo_step
from vestim.layout import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
from vestim.physics.adaptation import DEFAULT_FRICTION, FrictionAdaptation
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import DEFAULT_GAINS, vehicle_from_dict
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp

from conftest import custom_scenario

ESTIMATORS = ("smo", "ekf", "ukf")
#: Errors are scored from here on [s] (as every study scores them).
T_FROM = 2.0


@pytest.fixture(scope="module")
def drives():
    """Truth and ideal 1 kHz sensors of the scenarios used here (plant step 1e-4 s)."""
    return {name: simulate(SCENARIOS[name], dt=1e-4, observer=False) for name in ("paper", "paper-mu", "mu-step", "wet")}


def _rows(name, columns):
    scenario = SCENARIOS[name]
    return scenario_rows(columns, scenario.observer_friction, scenario.observer_told_friction)


def _estimate(drives, name, estimator, friction=DEFAULT_FRICTION, initial="scenario", sensed=None):
    columns = drives[name]
    scenario = SCENARIOS[name]
    rows = _rows(name, columns if sensed is None else sensed)
    start = scenario.observer_initial if initial == "scenario" else None
    return get(estimator).run(scenario.observer_vehicle(get_vehicle()), columns["t"], rows, None, start, friction)


def get_vehicle():
    from vestim.physics.params import default_vehicle

    return default_vehicle()


def _rmse(result, columns, state):
    late = columns["t"] >= T_FROM
    return float(np.sqrt(np.mean((getattr(result, state)[late] - columns[state][late]) ** 2)))


# --- settings -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(lower=0.0), "friction.lower"),
        (dict(lower=1.2, upper=1.1), "friction bounds"),
        (dict(upper=2.5), "friction bounds"),
        (dict(forgetting_time=-1.0), "friction.forgetting_time"),
        (dict(excitation=math.nan), "friction.excitation"),
    ],
)
def test_settings_out_of_range_are_refused_by_name(changes, message):
    with pytest.raises(ParameterError, match=message):
        DEFAULT_FRICTION.replace(**changes)


def test_a_vehicle_file_friction_table_is_read_and_checked():
    from vestim.physics.params import default_vehicle_text
    import tomllib

    data = tomllib.loads(default_vehicle_text())
    assert vehicle_from_dict({**data, "friction": {"lower": 0.2, "upper": 1.1}}, "car.toml").friction == FrictionAdaptation(lower=0.2, upper=1.1)
    with pytest.raises(ParameterError, match="car.toml: unknown key 'friction.lowest'"):
        vehicle_from_dict({**data, "friction": {"lowest": 0.2}}, "car.toml")
    with pytest.raises(ParameterError, match="car.toml: friction bounds"):
        vehicle_from_dict({**data, "friction": {"lower": 0.9, "upper": 0.5}}, "car.toml")


def test_an_estimator_that_cannot_adapt_says_so(vehicle):
    def batch(vehicle, times, measurements, options, initial):
        raise AssertionError("not reached")

    toy = Estimator(name="toy-fixed", summary="a toy", role="estimator", batch=batch)
    with registered(toy):
        with pytest.raises(InputError, match="estimator 'toy-fixed' cannot estimate the friction.*smo"):
            toy.run(vehicle, np.zeros(1), np.zeros((1, MEASUREMENT_SIZE)), None, None, DEFAULT_FRICTION)


# --- the kernel ---------------------------------------------------------------------------


def _random_step_inputs(rng):
    state = initial_friction_state(DEFAULT_FRICTION)
    state[F_SCALE] = rng.uniform(0.5, 1.2)
    row = np.zeros(MEASUREMENT_SIZE)
    row[M_AX], row[M_AY], row[M_YAW_RATE] = rng.normal(0, 2), rng.normal(0, 4), rng.normal(0, 0.3)
    row[M_MU : M_MU + 4] = rng.uniform(0.3, 1.0)
    forces = rng.normal(0, 3000, 2)
    return state, row, rng.normal(0, 0.3), forces, rng.normal(0, 2000)


def test_the_compiled_kernel_equals_its_python(vehicle):
    rng = np.random.default_rng(7)
    params = kernel_parameters(vehicle)
    adaptation = settings_array(DEFAULT_FRICTION.replace(force_gate=1e5, yaw_gate=10.0, settle_time=1e-3, excitation=1.0, braking_gate=10.0, driving_gate=10.0))
    adapted = 0
    for _ in range(300):
        state, row, yaw_rate_hat, forces, moment = _random_step_inputs(rng)
        compiled, python = state.copy(), state.copy()
        for _ in range(5):  # a few steps: the filters and the settle time move
            adapt_friction(adaptation, compiled, params.vehicle, row, yaw_rate_hat, forces[0], forces[1], moment, 1e-3)
            adapt_friction.py_func(adaptation, python, params.vehicle, row, yaw_rate_hat, forces[0], forces[1], moment, 1e-3)
        np.testing.assert_array_equal(compiled, python)
        adapted += compiled[F_STATUS] == FRICTION_ADAPTING
    assert adapted > 50  # the comparison covered the adapting branch


def test_it_is_frozen_while_braking_or_driving_hard_and_adapts_between(vehicle):
    """Braking: frozen beyond 1 m/s^2 of deceleration.  Driving: beyond 1 m/s^2 with pure-slip tyres, 2 m/s^2 with combined slip."""
    params = kernel_parameters(vehicle)
    frozen, adapting = FRICTION_FROZEN, FRICTION_ADAPTING
    expected = {
        False: {-1.2: frozen, -0.9: adapting, 0.0: adapting, 0.9: adapting, 1.1: frozen, 1.9: frozen, 2.1: frozen},
        True: {-1.2: frozen, -0.9: adapting, 0.0: adapting, 0.9: adapting, 1.1: adapting, 1.9: adapting, 2.1: frozen},
    }
    for combined_slip, statuses in expected.items():
        adaptation = settings_array(DEFAULT_FRICTION.replace(force_gate=1e5, yaw_gate=10.0, settle_time=1e-3, excitation=1.0), combined_slip)
        found = {}
        for ax in statuses:
            state, row, _, _, _ = _random_step_inputs(np.random.default_rng(3))
            row[M_AX], row[M_AY] = ax, 0.0
            for _ in range(5):
                adapt_friction(adaptation, state, params.vehicle, row, row[M_YAW_RATE], 0.0, 0.0, 1500.0, 1e-3)
            found[ax] = int(state[F_STATUS])
        assert found == statuses, combined_slip


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), lower=st.floats(0.05, 0.9), width=st.floats(0.05, 1.0), dt=st.sampled_from([1e-4, 1e-3, 0.02, 0.2]))
def test_the_friction_never_leaves_its_bounds_nor_outruns_its_rate(vehicle, seed, lower, width, dt):
    rng = np.random.default_rng(seed)
    adaptation = FrictionAdaptation(lower=lower, upper=min(lower + width, 2.0), force_gate=1e6, yaw_gate=100.0, settle_time=1e-4, excitation=1.0)
    flat = settings_array(adaptation)
    params = kernel_parameters(vehicle)
    state, row, _, _, _ = _random_step_inputs(rng)
    told = row[M_MU : M_MU + 4].max()
    state[F_SCALE] = 0.5 * (adaptation.lower + adaptation.upper) / told  # inside; frozen or adapting, it stays inside
    row[M_AX] = rng.uniform(-0.9, 0.9)  # below the braking gate: it adapts
    for _ in range(200):  # adversarial data: moments, yaw rates and accelerations that fit no friction
        row[M_YAW_RATE], row[M_AY] = rng.normal(0, 1.0), rng.normal(0, 8.0)
        before = state[F_SCALE]
        adapt_friction(flat, state, params.vehicle, row, 0.0, 0.0, 0.0, rng.normal(0, 1e5), dt)
        highest = state[F_SCALE] * told
        assert adaptation.lower * (1 - 1e-12) <= highest <= adaptation.upper * (1 + 1e-12)
        grip = math.sqrt(state[F_ACCELERATION_FILTERED]) / GRAVITY
        floored = highest == pytest.approx(min(grip, adaptation.upper), rel=1e-12) and state[F_SCALE] > before
        assert floored or abs(state[F_SCALE] - before) * told <= adaptation.rate_limit * dt * (1 + 1e-12)  # the grip floor alone may be faster
        assert 0.0 < 1.0 / state[F_INFORMATION] <= adaptation.gain_limit * (1 + 1e-12)
        if state[F_STATUS] == FRICTION_FROZEN:
            assert state[F_SCALE] == before or floored  # frozen: it does not move, but for the grip in use


def test_a_reset_estimate_restarts_the_friction(vehicle):
    params = kernel_parameters(vehicle)
    adaptation = settings_array(DEFAULT_FRICTION)
    friction = initial_friction_state(DEFAULT_FRICTION)
    friction[F_SCALE], friction[F_INFORMATION] = 0.6, 100.0
    row = np.zeros(MEASUREMENT_SIZE)
    row[M_OMEGA : M_OMEGA + 4] = 80.0
    row[M_MU : M_MU + 4] = 1.0
    vx, vy, r, flags = guarded_adaptive_smo_step(
        params.vehicle, params.tyre, gains_array(DEFAULT_GAINS), adaptation, friction, math.nan, 0.0, 0.0, row, 1e-3, unit_scratch()
    )  # fmt: skip
    assert flags & 2  # FLAG_RESET: restarted from the measurement
    assert math.isfinite(vx) and friction[F_SCALE] == 1.0 and friction[F_INFORMATION] == 1.0 / DEFAULT_FRICTION.gain_limit


# --- on the simulated truth ---------------------------------------------------------------


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_paper_mu_converges_on_the_true_friction(drives, estimator):
    columns = drives["paper-mu"]
    known = _estimate(drives, "paper-mu", estimator, None, initial="log")
    result = _estimate(drives, "paper-mu", estimator, initial="log")
    at_4 = np.searchsorted(columns["t"], 4.0)
    assert abs(result.mu[at_4].max() - 1.0) <= 0.05  # the truth's road friction (left wheels, and all before 6 s)
    assert _rmse(result, columns, "vy") <= 0.04 and _rmse(result, columns, "vx") <= 0.05
    assert _rmse(known, columns, "vy") > 0.1  # the friction told 20% low spoils it
    assert set(np.asarray(result.friction)) == {"adapting", "frozen"}
    assert set(np.asarray(known.friction)) == {"known"}


def test_paper_mu_from_the_papers_initial_error(drives):
    columns = drives["paper-mu"]
    result = _estimate(drives, "paper-mu", "smo")
    assert abs(result.mu[np.searchsorted(columns["t"], 4.0)].max() - 1.0) <= 0.05
    assert _rmse(result, columns, "vy") <= 0.04 and _rmse(result, columns, "vx") <= 0.05


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_a_right_model_is_not_spoiled(drives, estimator):
    columns = drives["paper"]
    known = _estimate(drives, "paper", estimator, None, initial="log")
    result = _estimate(drives, "paper", estimator, initial="log")
    for state in ("vx", "vy"):
        assert _rmse(result, columns, state) <= _rmse(known, columns, state) + 1e-3
        assert _rmse(result, columns, state) <= 1e-3  # the row: the right model stays right
    truth = np.column_stack([columns[f"mu_{wheel}"] for wheel in ("fl", "fr", "rl", "rr")])  # the mu-split from 6 s
    assert np.abs(result.mu - truth).max() <= 0.02


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_mu_step_is_followed(drives, estimator):
    columns = drives["mu-step"]
    result = _estimate(drives, "mu-step", estimator)
    t = columns["t"]
    assert _rmse(result, columns, "vy") <= 0.08
    wrong = np.flatnonzero((t >= 6.0) & (np.abs(result.vy - columns["vy"]) > 0.05))
    assert wrong.size and t[wrong[-1]] - 6.0 <= 1.5  # back within 0.05 m/s of the truth for good
    assert abs(result.mu[-1].max() - 0.5) <= 0.05


def test_the_kalman_filters_consider_the_friction_change_in_their_covariance():
    """F8: nothing while the friction holds; a rank-one widening along g, exactly symmetric; a density; a jump counts as the fastest move."""
    from vestim.estimators.streaming import consider_friction_change

    rng = np.random.default_rng(8)
    for kernel in (consider_friction_change, consider_friction_change.py_func):
        P = np.diag([1.0, 2.0, 3.0])
        kernel(P, 1.0, -2.0, 0.5, 0.0, 1e-3, 0.3, 0.002)
        assert np.array_equal(P, np.diag([1.0, 2.0, 3.0]))  # the friction held: P as it was
        g = rng.normal(0.0, 3.0, 3)
        added = np.zeros((3, 3))
        kernel(added, *g, 0.002, 1e-3, 0.3, 0.002)
        assert np.array_equal(added, added.T) and np.linalg.matrix_rank(added, tol=1e-12) == 1 and np.all(np.diag(added) > 0.0)
        across = np.cross(g, [1.0, 0.0, 0.0])
        assert np.abs(added @ across).max() < 1e-12 * np.abs(added).max()  # nothing across g
        halves = np.zeros((3, 3))
        kernel(halves, *g, 0.001, 5e-4, 0.3, 0.001)
        kernel(halves, *g, 0.001, 5e-4, 0.3, 0.001)
        assert np.allclose(halves, added, rtol=1e-13, atol=0.0)  # two half steps at the same rate: what one step adds
        jump = np.zeros((3, 3))
        kernel(jump, *g, 0.5, 1e-3, 0.3, 0.002)  # the grip floor jumping in one sample: counted as the fastest move
        assert np.allclose(jump, added, rtol=1e-13, atol=0.0)
        kernel(jump, *g, -0.5, 1e-9, 0.3, 2e-9)
        assert np.isfinite(jump).all() and np.abs(jump).max() < 2 * np.abs(added).max()  # no 1/dt blow-up


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_wet_road(drives, estimator):
    columns = drives["wet"]
    result = _estimate(drives, "wet", estimator)
    assert _rmse(result, columns, "vy") <= 0.05 and _rmse(result, columns, "vx") <= 0.08
    assert abs(result.mu[-1].max() - 0.6) <= 0.03


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_a_straight_drive_does_not_move_the_friction(vehicle, estimator):
    straight = custom_scenario("straight", 60.0, truth_initial=(27.78, 0.0, 0.0))
    columns = simulate(straight, vehicle, dt=1e-3, observer=False)
    rows = scenario_rows(esp(seed=3).apply(columns))
    result = get(estimator).run(vehicle, columns["t"], rows, None, None, DEFAULT_FRICTION)
    assert np.ptp(result.mu.max(axis=1)) <= 0.02


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_streaming_equals_batch_with_the_friction_estimated(drives, estimator):
    columns = drives["paper-mu"]
    rows = _rows("paper-mu", columns)[:4000].copy()
    rows[1500:1510, M_AY] = np.nan  # a gap: skipped, the friction frozen
    times = columns["t"][:4000]
    spec = get(estimator)
    batch = spec.run(get_vehicle(), times, rows, None, (27.0, 0.0, 0.0), DEFAULT_FRICTION)
    stream = spec.streaming(get_vehicle(), spec.defaults, (27.0, 0.0, 0.0), DEFAULT_FRICTION)
    statuses = []
    for k in range(times.size):
        row = rows[k]
        sample = Sample(times[k], row[M_AX], row[M_AY], row[M_YAW_RATE], *row[M_OMEGA : M_OMEGA + 4], row[M_STEER], *row[M_MU : M_MU + 4])
        estimate = stream.step(sample)
        assert (estimate.vx, estimate.vy, estimate.yaw_rate) == (batch.vx[k], batch.vy[k], batch.yaw_rate[k])
        assert estimate.mu == tuple(batch.mu[k])
        statuses.append(estimate.friction_status)
    assert statuses == list(np.asarray(batch.friction))
    assert "adapting" in statuses and statuses[1505] == "frozen"
    assert np.isfinite(batch.vx).all() and np.ptp(batch.mu[1500:1511].max(axis=1)) == 0.0


@pytest.mark.parametrize("estimator", ("ekf", "ukf"))
def test_a_gap_in_the_data_restarts_the_filters(drives, estimator):
    """After a 2 s dropout a Kalman filter predicts over the gap; the friction does not take the gap as one long step."""
    columns = drives["paper-mu"]
    rows = _rows("paper-mu", columns)[:6000].copy()
    rows[2000:4000] = np.nan
    result = get(estimator).run(get_vehicle(), columns["t"][:6000], rows, None, (27.78, 0.0, 0.0), DEFAULT_FRICTION)
    used = result.mu.max(axis=1)
    assert np.asarray(result.friction)[4000] == "frozen" and used[4001] == used[4000]  # the first sample after the gap: nothing learnt over it
    assert np.isnan(used[2000:4000]).all()  # those rows' friction is missing, so is the friction used with them
    assert np.isfinite(result.vx).all() and abs(used[-1] - 1.0) <= 0.05


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_a_log_in_parts_equals_it_whole(drives, estimator):
    from vestim.pipeline.log_estimate import estimate_in_parts
    from vestim.pipeline.rows import held_signals

    columns = drives["paper-mu"]
    sensed = {**columns, **{f"mu_{wheel}": 0.8 * columns[f"mu_{wheel}"] for wheel in ("fl", "fr", "rl", "rr")}}
    signals = held_signals(sensed, "paper-mu")
    spec = get(estimator)
    whole = spec.run(get_vehicle(), columns["t"], signals.rows(), None, None, DEFAULT_FRICTION)
    in_parts = estimate_in_parts(spec, get_vehicle(), columns["t"], signals, part_samples=997, friction=DEFAULT_FRICTION)
    for field in ("vx", "vy", "yaw_rate", "mu"):
        np.testing.assert_array_equal(getattr(in_parts, field), getattr(whole, field))
    assert list(np.asarray(in_parts.friction)) == list(np.asarray(whole.friction))


def test_results_carry_the_friction_in_their_table(drives):
    result = _estimate(drives, "paper-mu", "smo")
    frame = result.to_pandas()
    assert list(frame.columns[-5:]) == ["mu_hat_fl", "mu_hat_fr", "mu_hat_rl", "mu_hat_rr", "friction_status"]
    table = result.to_arrow()
    assert table.column_names == list(frame.columns)
    assert dataclasses.replace(result, mu=None, friction=None, std=None).to_pandas().shape[1] == 6
