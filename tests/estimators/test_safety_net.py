"""The safety net: vx from the wheels where the car rolls freely (better than the estimator and than the wheels' mean there, out of the way elsewhere); vy towards 0 where the kinematics contradict the model, untouched where it is right."""

import dataclasses

import numpy as np
import pandas as pd
import pytest
from conftest import custom_scenario

from vestim.errors import InputError
from vestim.estimators.safety_net import (
    FREE_ROLLING_ACCELERATION,
    S_CORRECTION,
    SAFETY_NET_OFF,
    SOURCE_LABELS,
    STATE_SIZE,
    apply_safety_net,
    initial_state,
)
from vestim.layout import E_VX, M_OMEGA, MEASUREMENT_FIELDS, per_wheel
from vestim.physics.model import kernel_parameters
from vestim.pipeline.log_estimate import estimate, estimate_in_parts
from vestim.pipeline.rows import held_signals
from vestim.simulation.loop import run_scenario
from vestim.simulation.sensors import ESP_NOISE, SensorModel

#: An ax bias [m/s^2] (a 1.5% grade or a tilted sensor), beside the ESP-grade noise.
AX_BIAS = 0.15
T_FROM = 2.0


def _log(vehicle, scenario, seed=3):
    columns = run_scenario(scenario, vehicle, dt=1e-3, record_interval=1e-2, observer=False).columns
    sensed = SensorModel(noise=dict(ESP_NOISE), bias={"ax": AX_BIAS}, seed=seed).apply(columns)
    keep = ["t", *MEASUREMENT_FIELDS[:8]]
    return pd.DataFrame({name: sensed[name] for name in keep}), columns


def _weave(t):
    return 0.02 * np.sin(2 * np.pi * 0.3 * t)


@pytest.fixture(scope="module")
def coasting(vehicle):
    """20 m/s, no torque, a gentle weave (|ay| < 2 m/s^2): the car rolls freely throughout."""
    return _log(vehicle, custom_scenario("coast", 12.0, steer=_weave))


@pytest.fixture(scope="module")
def braking(vehicle):
    """The weave, then a brake of about 3 m/s^2 from t = 6 s to 9 s, then coasting again."""

    def torque(t):
        brake = np.where((t >= 6.0) & (t < 9.0), -300.0, 0.0)
        return np.repeat(brake[:, None], 4, axis=1)

    return _log(vehicle, custom_scenario("brake", 14.0, steer=_weave, torque=torque))


def _rmse(values):
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.mark.parametrize("observer", ["smo", "ekf"])
def test_at_free_rolling_vx_is_closer_than_the_estimators_and_than_the_wheels_mean(vehicle, coasting, observer):
    log, truth = coasting
    late = truth["t"] >= T_FROM
    alone = estimate(log, vehicle, observer=observer, safety_net=SAFETY_NET_OFF, checks="off").result
    led = estimate(log, vehicle, observer=observer, checks="off").result
    wheels = log[list(per_wheel("omega"))].to_numpy().mean(axis=1) * vehicle.wheel_radius
    error = {name: _rmse((values - truth["vx"])[late]) for name, values in (("alone", alone.vx), ("led", led.vx), ("wheels", wheels))}
    assert error["led"] < error["wheels"] and error["led"] < 0.5 * error["alone"], error
    assert np.mean(np.asarray(led.vx_source)[late] == "wheels") > 0.95
    assert alone.vx_source is None and np.array_equal(led.yaw_rate, alone.yaw_rate)


def test_braking_hands_vx_to_the_estimator_and_the_correction_fades(vehicle, braking):
    log, truth = braking
    t = truth["t"]
    alone = estimate(log, vehicle, observer="ekf", safety_net=SAFETY_NET_OFF, checks="off").result
    led = estimate(log, vehicle, observer="ekf", checks="off").result
    source = np.asarray(led.vx_source)
    hard = (t > 6.3) & (t < 9.0)
    assert np.all(np.abs(log["ax"].to_numpy()[hard]) > FREE_ROLLING_ACCELERATION) and np.all(source[hard] == "estimator")
    correction = np.abs(led.vx - alone.vx)
    at = {time: correction[np.searchsorted(t, time)] for time in (6.3, 8.9)}
    assert at[8.9] < 0.2 * at[6.3], at  # faded (time constant 1 s), without a step at the change
    assert np.max(np.abs(np.diff(led.vx[(t > 5.5) & (t < 7.0)]))) < 0.05
    assert np.mean(source[t > 11.0] == "wheels") > 0.9  # rolling freely again


def test_the_compiled_stage_equals_its_python_function(vehicle, braking):
    log, _ = braking
    rows = held_signals({name: log[name].to_numpy() for name in log.columns}, "log", nominal_mu=1.0).rows()
    alone = estimate(log, vehicle, observer="smo", safety_net=SAFETY_NET_OFF, checks="off").result
    outputs = []
    for kernel in (apply_safety_net, apply_safety_net.py_func):
        estimates = np.column_stack([alone.vx, alone.vy, alone.yaw_rate])
        sources, weights, state = np.empty(len(log), dtype=np.uint8), np.empty(len(log)), initial_state()
        assert state.size == STATE_SIZE
        kernel(kernel_parameters(vehicle).vehicle, log["t"].to_numpy(), rows, estimates, state, sources, weights)
        outputs.append((estimates, sources, state, weights))
    np.testing.assert_allclose(outputs[0][0], outputs[1][0], rtol=1e-13, atol=1e-12)
    assert np.array_equal(outputs[0][1], outputs[1][1]) and set(np.unique(outputs[0][1])) == {0, 1}
    assert np.isclose(outputs[0][2][S_CORRECTION], outputs[1][2][S_CORRECTION], rtol=1e-12)
    np.testing.assert_allclose(outputs[0][3], outputs[1][3], rtol=1e-12, atol=1e-12)


def _mirrored(log):
    mirror = log.copy()
    for name in ("ay", "yaw_rate", "steer"):
        mirror[name] = -log[name]
    mirror["omega_fl"], mirror["omega_fr"] = log["omega_fr"], log["omega_fl"]
    mirror["omega_rl"], mirror["omega_rr"] = log["omega_rr"], log["omega_rl"]
    return mirror


def test_a_mirrored_drive_gives_the_same_vx_and_sources(vehicle, braking):
    log, _ = braking
    here = estimate(log, vehicle, observer="ekf", checks="off").result
    there = estimate(_mirrored(log), vehicle, observer="ekf", checks="off").result
    np.testing.assert_allclose(there.vx, here.vx, rtol=0, atol=1e-9)
    np.testing.assert_allclose(there.vy, -here.vy, rtol=0, atol=1e-9)
    assert np.array_equal(np.asarray(there.vx_source), np.asarray(here.vx_source))


def test_a_log_in_parts_equals_the_whole_log(vehicle, braking):
    from vestim.estimators import get

    log, _ = braking
    columns = {name: log[name].to_numpy() for name in log.columns}
    whole = estimate_in_parts(get("ukf"), vehicle, columns["t"], held_signals(columns, "log", nominal_mu=1.0), safety_net="on")
    parts = estimate_in_parts(get("ukf"), vehicle, columns["t"], held_signals(columns, "log", nominal_mu=1.0), part_samples=337, safety_net="on")
    assert np.array_equal(whole.vx, parts.vx) and np.array_equal(whole.vy, parts.vy) and np.array_equal(np.asarray(whole.vx_source), np.asarray(parts.vx_source))
    assert list(whole.vx_source.categories) == list(SOURCE_LABELS)


def test_a_sample_without_wheel_speeds_keeps_the_correction_and_leaves_vx_to_the_estimator(vehicle, coasting):
    log, _ = coasting
    rows = held_signals({name: log[name].to_numpy() for name in log.columns}, "log", nominal_mu=1.0).rows()
    alone = estimate(log, vehicle, observer="ekf", safety_net=SAFETY_NET_OFF, checks="off").result
    estimates = np.column_stack([alone.vx, alone.vy, alone.yaw_rate])
    rows[500:520, M_OMEGA + 2] = np.nan
    sources, weights, state = np.empty(len(log), dtype=np.uint8), np.empty(len(log)), initial_state()
    apply_safety_net(kernel_parameters(vehicle).vehicle, log["t"].to_numpy(), rows, estimates, state, sources, weights)
    assert np.all(sources[500:520] == 0) and np.all(np.isfinite(estimates[:, E_VX])) and np.all(weights[500:520] == weights[499])
    held = estimates[500:520, E_VX] - alone.vx[500:520]
    assert np.allclose(held, held[0])  # the correction held, not reset


def test_an_unknown_mode_is_refused_in_one_line(vehicle, coasting):
    log, _ = coasting
    with pytest.raises(InputError, match="safety_net must be one of on, off"):
        estimate(log, vehicle, safety_net="always")


def test_the_estimate_table_has_the_vx_source_column(vehicle, coasting):
    log, _ = coasting
    frame = estimate(log, vehicle, checks="off").to_pandas()
    assert "vx_source" in frame and set(frame["vx_source"].astype(str)) <= set(SOURCE_LABELS)
    assert "vy_weight" in frame and frame["vy_weight"].between(0.0, 1.0).all()
    frame_off = dataclasses.replace(estimate(log, vehicle, checks="off", safety_net=SAFETY_NET_OFF).result).to_pandas()
    assert "vx_source" not in frame_off and "vy_weight" not in frame_off


# --- vy: towards 0 where the kinematics contradict the model ---


def _synthetic(vy_hat, ay, yaw_rate=0.0, vx=20.0, rate=100.0):
    """Rows of a car rolling straight at ``vx`` with the given ay and yaw rate, and an estimate with ``vy_hat`` (arrays of one length)."""
    count = vy_hat.size
    rows = np.zeros((count, len(MEASUREMENT_FIELDS)))
    rows[:, MEASUREMENT_FIELDS.index("ay")] = ay
    rows[:, MEASUREMENT_FIELDS.index("yaw_rate")] = yaw_rate
    rows[:, M_OMEGA : M_OMEGA + 4] = vx / 0.3
    rows[:, MEASUREMENT_FIELDS.index("mu_fl") :] = 1.0
    estimates = np.column_stack([np.full(count, vx), vy_hat, np.full(count, yaw_rate)])
    return np.arange(count) / rate, rows, estimates


def _net(vehicle, times, rows, estimates):
    sources, weights = np.empty(times.size, dtype=np.uint8), np.empty(times.size)
    out = estimates.copy()
    apply_safety_net(kernel_parameters(vehicle).vehicle, times, rows, out, initial_state(), sources, weights)
    return out, weights


def test_a_drift_the_kinematics_share_with_the_estimate_is_no_doubt(vehicle):
    """vy_hat steady at 0.5 m/s while ay - vx r is a constant 0.2 m/s^2 (an ay bias, a bank): the band sees a ramp, which it removes: w -> 1."""
    times, rows, estimates = _synthetic(np.full(2000, 0.5), ay=0.2)
    out, weights = _net(vehicle, times, rows, estimates)
    assert weights[-1] > 0.99 and np.all((weights >= 0.0) & (weights <= 1.0))
    np.testing.assert_array_equal(out[:, 1], weights * estimates[:, 1])


def test_a_vy_the_kinematics_do_not_show_is_shrunk(vehicle):
    """vy_hat swings by 0.3 m/s at 0.5 Hz while ay = vx r (no lateral acceleration beyond the turn's): the model's vy is contradicted: w falls."""
    times = np.arange(2000) / 100.0
    _, rows, estimates = _synthetic(0.3 * np.sin(2 * np.pi * 0.5 * times), ay=0.0)
    _, weights = _net(vehicle, times, rows, estimates)
    assert np.mean(weights[times > 5.0]) < 0.3


def test_where_the_model_is_right_vy_keeps_the_estimators(vehicle):
    """The paper's car through its own file, a steer ramp to 8 m/s^2 at 20 m/s, ESP noise and an ay bias: the net's vy within 5% of the estimator's error."""
    log, truth = _log(vehicle, custom_scenario("ramp", 10.0, steer=lambda t: np.minimum(t / 2, 1.0) * 0.06))
    late = truth["t"] >= T_FROM
    for observer in ("smo", "ekf"):
        alone = estimate(log, vehicle, observer=observer, safety_net=SAFETY_NET_OFF, checks="off").result
        netted = estimate(log, vehicle, observer=observer, checks="off").result
        assert _rmse((netted.vy - truth["vy"])[late]) <= 1.05 * _rmse((alone.vy - truth["vy"])[late]), observer
        assert np.mean(netted.vy_weight[late]) > 0.9
        np.testing.assert_array_equal(netted.vy, netted.vy_weight * alone.vy)


def test_a_file_with_the_cg_off_gets_more_doubt_than_the_right_one(vehicle):
    """A gentle weave at 10 m/s (vy = 0 is 0.03 m/s off): with the CG 0.3 m off in the file the kinematics contradict more and the weight is lower.

    The shrinkage is chosen on a family (docs/generalization.md): on this one drive it costs 6%
    (the CG's error follows the yaw rate, and so vy itself); it stays within 10% of the
    estimator and far from the trivial answer's error.
    """
    log, truth = _log(vehicle, custom_scenario("slow weave", 12.0, steer=lambda t: 0.02 * np.sin(2 * np.pi * 0.4 * t), truth_initial=(10.0, 0.0, 0.0)))
    late = truth["t"] >= T_FROM
    rough = dataclasses.replace(vehicle, lf=vehicle.lf + 0.3, lr=vehicle.lr - 0.3)
    right, wrong = (estimate(log, file, observer="ekf", checks="off").result for file in (vehicle, rough))
    alone = estimate(log, rough, observer="ekf", safety_net=SAFETY_NET_OFF, checks="off").result
    assert np.mean(wrong.vy_weight[late]) < np.mean(right.vy_weight[late]) - 0.1
    error = _rmse((wrong.vy - truth["vy"])[late])
    assert error < 1.1 * _rmse((alone.vy - truth["vy"])[late]) and error < 0.6 * _rmse(truth["vy"][late])
