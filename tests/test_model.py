"""The model kernels: kinematics, loads, the algebraic loop, and compiled == py_func."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim import model
from vestim.model import (
    LOW_SPEED,
    OMEGA,
    STATE_SIZE,
    UNIT_SIZE,
    brake_torque,
    kernel_parameters,
    normal_load,
    plant_derivative,
    resultant_forces,
    tyre_forces_per_load,
    unit_forces,
    wheel_centre_velocity,
    wheel_slips,
)
from vestim.params import GRAVITY


@pytest.fixture(scope="module")
def params(vehicle):
    return kernel_parameters(vehicle)


def test_pure_yaw_moves_the_wheels_as_a_rigid_body(params, vehicle):
    r = 0.4
    expected = {
        0: (-r * vehicle.track_front / 2, r * vehicle.lf),  # fl moves back and left (erratum 2)
        1: (r * vehicle.track_front / 2, r * vehicle.lf),
        2: (-r * vehicle.track_rear / 2, -r * vehicle.lr),
        3: (r * vehicle.track_rear / 2, -r * vehicle.lr),
    }
    for wheel, (vx, vy) in expected.items():
        assert wheel_centre_velocity(params.vehicle, wheel, 0.0, 0.0, r) == pytest.approx((vx, vy))


def test_slips_at_standstill_are_finite(params):
    for wheel in range(4):
        slip_ratio, lateral_slip = wheel_slips(params.vehicle, wheel, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
        assert slip_ratio == 0.0 and lateral_slip == 0.0
        slip_ratio, lateral_slip = wheel_slips(params.vehicle, wheel, 0.0, 0.1, 0.0, 3.0, 1.0, 0.0)
        assert math.isfinite(slip_ratio) and -1.0 <= lateral_slip <= 1.0


def test_slips_match_paper_equations_above_low_speed(params, vehicle):
    """Eqs 23-26 as printed (with erratum 2), for forward driving above LOW_SPEED."""
    vx, vy, r, omega, steer = 20.0, 0.6, 0.2, 66.0, 0.05
    v_xi = vx - r * vehicle.track_front / 2
    v_yi = vy + r * vehicle.lf
    alpha = steer - math.atan(v_yi / v_xi)  # eq 26
    big_v = math.hypot(v_xi, v_yi) * math.cos(alpha)  # eq 25
    slip_ratio, lateral_slip = wheel_slips(params.vehicle, 0, vx, vy, r, omega, math.cos(steer), math.sin(steer))
    assert slip_ratio == pytest.approx((omega * vehicle.wheel_radius - big_v) / big_v, rel=1e-12)  # eq 23
    assert lateral_slip == pytest.approx(math.sin(alpha), rel=1e-12)  # eq 24


def test_reverse_driving_lateral_force_opposes_sliding(params):
    # moving backwards and drifting left: the tyre pushes right, as it does going forwards
    _, lateral_slip = wheel_slips(params.vehicle, 2, -5.0, 0.3, 0.0, -5.0 / 0.31, 1.0, 0.0)
    assert lateral_slip < 0.0
    _, forward = wheel_slips(params.vehicle, 2, 5.0, 0.3, 0.0, 5.0 / 0.31, 1.0, 0.0)
    assert lateral_slip == pytest.approx(forward)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.floats(-12, 12), st.floats(-12, 12))
def test_loads_balance_weight_pitch_and_roll(ax, ay):
    from vestim.params import default_vehicle

    vehicle = default_vehicle()
    flat = kernel_parameters(vehicle).vehicle
    loads = np.array([flat[model.LOAD_STATIC + i] + flat[model.LOAD_PER_AX + i] * ax + flat[model.LOAD_PER_AY + i] * ay for i in range(4)])
    x = flat[model.WHEEL_X : model.WHEEL_X + 4]
    y = flat[model.WHEEL_Y : model.WHEEL_Y + 4]
    weight = vehicle.mass * GRAVITY
    assert loads.sum() == pytest.approx(weight, rel=1e-12)
    assert (loads * x).sum() == pytest.approx(-vehicle.mass * vehicle.cg_height * ax, abs=1e-9 * weight)
    assert (loads * y).sum() == pytest.approx(-vehicle.mass * vehicle.cg_height * ay, abs=1e-9 * weight)
    for wheel in range(4):
        assert normal_load(flat, wheel, ax, ay) == max(loads[wheel], 0.0)


def test_algebraic_loop_is_solved_exactly(params):
    """The 2x2 solve equals a fixed-point iteration of loads -> forces -> accelerations."""
    state = np.array([22.0, 0.4, 0.25, 73.0, 74.5, 70.0, 71.0])
    out = np.empty(STATE_SIZE)
    unit = np.empty((4, UNIT_SIZE))
    torque = np.array([300.0, 300.0, -200.0, -200.0])
    mu = np.array([1.0, 0.5, 1.0, 0.5])
    brake = np.array([0.0, 100.0, 0.0, 50.0])
    ax, ay = plant_derivative(params.vehicle, params.tyre, state, 0.04, torque, brake, mu, unit, out)
    mass = params.vehicle[model.MASS]
    guess_x, guess_y = 0.0, 0.0
    for _ in range(200):
        fx, fy, _ = resultant_forces(params.vehicle, unit, guess_x, guess_y)
        guess_x, guess_y = fx / mass, fy / mass
    assert ax == pytest.approx(guess_x, rel=1e-12)
    assert ay == pytest.approx(guess_y, rel=1e-12)
    assert out[0] == pytest.approx(ax + state[1] * state[2])
    assert out[1] == pytest.approx(ay - state[0] * state[2])


def test_friction_scales_the_force(params):
    full = tyre_forces_per_load(params.tyre, 0, 0.05, 0.02, 1.0)
    half = tyre_forces_per_load(params.tyre, 0, 0.05, 0.02, 0.5)
    assert half == pytest.approx((full[0] / 2, full[1] / 2))


states = st.tuples(
    st.floats(-40, 40), st.floats(-5, 5), st.floats(-1.5, 1.5), *[st.floats(-150, 150)] * 4
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    states, st.floats(-0.6, 0.6), st.lists(st.floats(-2000, 2000), min_size=4, max_size=4),
    st.lists(st.floats(0, 3000), min_size=4, max_size=4), st.lists(st.floats(0.1, 1.2), min_size=4, max_size=4),
)  # fmt: skip
def test_compiled_kernels_equal_py_func(state, steer, torque, brake, mu):
    from vestim.params import default_vehicle

    p = kernel_parameters(default_vehicle())
    state = np.array(state)
    torque = np.array(torque)
    brake = np.array(brake)
    mu = np.array(mu)
    out_compiled, out_python = np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    unit_compiled, unit_python = np.empty((4, UNIT_SIZE)), np.empty((4, UNIT_SIZE))
    accel_compiled = plant_derivative(p.vehicle, p.tyre, state, steer, torque, brake, mu, unit_compiled, out_compiled)
    accel_python = plant_derivative.py_func(p.vehicle, p.tyre, state, steer, torque, brake, mu, unit_python, out_python)
    assert np.allclose(accel_compiled, accel_python, rtol=1e-12, atol=1e-9)
    assert np.allclose(out_compiled, out_python, rtol=1e-12, atol=1e-9)
    unit_forces.py_func(p.vehicle, p.tyre, state[0], state[1], state[2], state[OMEGA:], steer, mu, unit_python)
    assert np.allclose(unit_compiled, unit_python, rtol=1e-12, atol=1e-14)
    for wheel in range(4):
        args = (p.vehicle, wheel, state[0], state[1], state[2], state[OMEGA + wheel], math.cos(steer), math.sin(steer))
        assert np.allclose(wheel_slips(*args), wheel_slips.py_func(*args), rtol=1e-13, atol=1e-15)
        assert np.allclose(normal_load(p.vehicle, wheel, 3.0, -2.0), normal_load.py_func(p.vehicle, wheel, 3.0, -2.0))


def test_low_speed_floor_is_documented_constant(params):
    assert params.vehicle[model.LOW_SPEED_FLOOR] == LOW_SPEED > 0


def test_a_brake_opposes_the_rotation_and_holds_a_stopped_wheel():
    assert brake_torque(800.0, 50.0) == -800.0
    assert brake_torque(800.0, -50.0) == 800.0
    assert brake_torque(800.0, 0.0) == 0.0
    # below the hold speed it fades linearly: a stopped wheel is held, never turned backwards
    small = 0.25 * model.BRAKE_HOLD_SPEED
    assert brake_torque(800.0, small) == pytest.approx(-800.0 * 0.25)
    assert brake_torque(800.0, -small) == -brake_torque(800.0, small)
