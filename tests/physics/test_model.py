"""The model kernels: kinematics, loads, the algebraic loop, and compiled == py_func."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.constants import GRAVITY
from vestim.layout import S_OMEGA, STATE_SIZE, WHEEL_COUNT
from vestim.physics import model
from vestim.physics.model import (
    LAT_B,
    LAT_C,
    LAT_D,
    LAT_E,
    LONG_B,
    LONG_C,
    LONG_D,
    LONG_E,
    LOW_SPEED,
    STEER_DOMAIN,
    UNIT_BODY_X,
    UNIT_BODY_Y,
    UNIT_TYRE_LONG,
    UNIT_WHEEL_VX,
    brake_torque,
    kernel_parameters,
    normal_load,
    plant_derivative,
    resultant_forces,
    tyre_forces_per_load,
    unit_forces,
    unit_scratch,
    wheel_centre_velocity,
    wheel_slips,
)
from vestim.physics.params import AxleTyres
from vestim.physics.tyre import TyreCurve, magic_formula

#: Largest difference allowed between the lane kernels and the per-wheel libm reference.
REFERENCE_TOLERANCE = 1e-13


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
    from vestim.physics.params import default_vehicle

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
    unit = unit_scratch()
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
    from vestim.physics.params import default_vehicle

    p = kernel_parameters(default_vehicle())
    state = np.array(state)
    torque = np.array(torque)
    brake = np.array(brake)
    mu = np.array(mu)
    out_compiled, out_python = np.empty(STATE_SIZE), np.empty(STATE_SIZE)
    unit_compiled, unit_python = unit_scratch(), unit_scratch()
    accel_compiled = plant_derivative(p.vehicle, p.tyre, state, steer, torque, brake, mu, unit_compiled, out_compiled)
    accel_python = plant_derivative.py_func(p.vehicle, p.tyre, state, steer, torque, brake, mu, unit_python, out_python)
    assert np.allclose(accel_compiled, accel_python, rtol=1e-12, atol=1e-9)
    assert np.allclose(out_compiled, out_python, rtol=1e-12, atol=1e-9)
    unit_forces.py_func(p.vehicle, p.tyre, state[0], state[1], state[2], state[S_OMEGA:], steer, mu, unit_python)
    assert np.allclose(unit_compiled, unit_python, rtol=1e-12, atol=1e-14)
    for wheel in range(4):
        args = (p.vehicle, wheel, state[0], state[1], state[2], state[S_OMEGA + wheel], math.cos(steer), math.sin(steer))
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


def _distinct_tyres(vehicle):
    """The vehicle with four different curves (front/rear, longitudinal/lateral), so that a layout mix-up shows."""
    return vehicle.replace(
        tyre_front=AxleTyres(TyreCurve.from_peak(1.1, 0.85, 0.15), TyreCurve.from_peak(1.0, 0.8, 0.2)),
        tyre_rear=AxleTyres(TyreCurve.from_peak(0.95, 0.7, 0.12), TyreCurve.from_peak(1.05, 0.9, 0.25)),
        nominal_mu=1.1,
    )


def test_tyre_layout_is_lane_major(vehicle):
    custom = _distinct_tyres(vehicle)
    tyre = kernel_parameters(custom).tyre
    assert tyre.shape == (model.TYRE_SIZE,) and tyre.flags.c_contiguous
    for wheel, axle in enumerate((custom.tyre_front, custom.tyre_front, custom.tyre_rear, custom.tyre_rear)):
        for (b, c, d, e), curve in (((LONG_B, LONG_C, LONG_D, LONG_E), axle.longitudinal), ((LAT_B, LAT_C, LAT_D, LAT_E), axle.lateral)):
            assert (tyre[b + wheel], tyre[c + wheel], tyre[d + wheel], tyre[e + wheel]) == (curve.B, curve.C, curve.D / 1.1, curve.E)
    # the eight entries from each LONG_x are that coefficient of all eight curves (the lanes of magic_formula_lanes)
    for first_long, first_lat in ((LONG_B, LAT_B), (LONG_C, LAT_C), (LONG_D, LAT_D), (LONG_E, LAT_E)):
        assert first_lat == first_long + WHEEL_COUNT


def _reference_unit_forces(vehicle, vx, vy, yaw_rate, omega, steer, mu):
    """Eqs 4-15, 23-34 per wheel from the Vehicle object, with libm (math) and vestim.physics.tyre.magic_formula."""
    positions = ((vehicle.lf, vehicle.track_front / 2), (vehicle.lf, -vehicle.track_front / 2),
                 (-vehicle.lr, vehicle.track_rear / 2), (-vehicle.lr, -vehicle.track_rear / 2))  # fmt: skip
    axles = (vehicle.tyre_front, vehicle.tyre_front, vehicle.tyre_rear, vehicle.tyre_rear)
    rows = []
    for wheel, ((x, y), axle) in enumerate(zip(positions, axles)):
        angle = steer if wheel < 2 else 0.0
        v_body_x, v_body_y = vx - yaw_rate * y, vy + yaw_rate * x
        v_x = v_body_x * math.cos(angle) + v_body_y * math.sin(angle)
        v_y = -v_body_x * math.sin(angle) + v_body_y * math.cos(angle)
        floor = max(abs(v_x), LOW_SPEED)
        slip_ratio = (omega[wheel] * vehicle.wheel_radius - v_x) / floor
        lateral_slip = -v_y / math.hypot(v_y, floor)
        scale = mu[wheel] / vehicle.nominal_mu
        long, lat = axle.longitudinal, axle.lateral
        traction = scale * magic_formula(slip_ratio, long.B, long.C, long.D, long.E)
        side = scale * magic_formula(lateral_slip, lat.B, lat.C, lat.D, lat.E)
        rows.append((traction, traction * math.cos(angle) - side * math.sin(angle), traction * math.sin(angle) + side * math.cos(angle), v_x))
    return np.array(rows)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.floats(-40, 40), st.floats(-5, 5), st.floats(-1.5, 1.5), st.lists(st.floats(-150, 150), min_size=4, max_size=4),
    st.floats(-1.2, 1.2), st.lists(st.floats(0.1, 1.2), min_size=4, max_size=4),
)  # fmt: skip
def test_lane_unit_forces_equal_the_per_wheel_libm_reference(vx, vy, yaw_rate, omega, steer, mu):
    from vestim.physics.params import default_vehicle

    vehicle = _distinct_tyres(default_vehicle())
    p = kernel_parameters(vehicle)
    unit = unit_scratch()
    unit_forces(p.vehicle, p.tyre, vx, vy, yaw_rate, np.array(omega), steer, np.array(mu), unit)
    reference = _reference_unit_forces(vehicle, vx, vy, yaw_rate, omega, steer, mu)
    for column, first in enumerate((UNIT_TYRE_LONG, UNIT_BODY_X, UNIT_BODY_Y)):
        assert np.abs(unit[first : first + WHEEL_COUNT] - reference[:, column]).max() <= REFERENCE_TOLERANCE
    assert np.allclose(unit[UNIT_WHEEL_VX : UNIT_WHEEL_VX + WHEEL_COUNT], reference[:, 3], rtol=1e-14, atol=1e-13)


def test_rear_wheels_do_not_steer_and_the_steer_domain_is_the_sine_domain(params):
    omega = np.full(4, 60.0)
    mu = np.ones(4)
    straight, steered = unit_scratch(), unit_scratch()
    unit_forces(params.vehicle, params.tyre, 20.0, 0.3, 0.1, omega, 0.0, mu, straight)
    unit_forces(params.vehicle, params.tyre, 20.0, 0.3, 0.1, omega, -0.5, mu, steered)
    rear = slice(2, 4)
    for first in (UNIT_TYRE_LONG, UNIT_BODY_X, UNIT_BODY_Y, UNIT_WHEEL_VX):
        assert np.array_equal(steered[first:][rear], straight[first:][rear])  # the same bits
    assert not np.array_equal(steered[UNIT_BODY_Y : UNIT_BODY_Y + 2], straight[UNIT_BODY_Y : UNIT_BODY_Y + 2])
    from vestim.estimators.guard import STEER_BOUND
    from vestim.physics import fastmath

    assert STEER_BOUND < STEER_DOMAIN == fastmath.SIN_DOMAIN


def _host_has(*features):
    from llvmlite import binding as llvm

    host = llvm.get_host_cpu_features()
    return all(host.get(feature, False) for feature in features)


@pytest.mark.skipif(not _host_has("avx2", "fma"), reason="packed fma needs AVX2 and FMA")
def test_the_wheel_loop_vectorizes_where_the_plant_model_is_inlined():
    # compiled afresh (inspection is off for cached code): a loop over plant-model evaluations,
    # the shape of the RK4 stages; the wheel loop must run packed (four wheels per instruction)
    from numba import njit

    from vestim.layout import IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
    from vestim.physics.params import default_vehicle
    from vestim.physics.plant import input_derivative

    def chain(vehicle, tyre, state, inputs, count):
        unit = unit_scratch()
        rates = np.empty(STATE_SIZE)
        for _ in range(count):
            input_derivative(vehicle, tyre, state, inputs, unit, rates)
        return rates

    compiled = njit(cache=False, error_model="numpy")(chain)
    inputs = np.zeros(INPUT_SIZE)
    inputs[IN_STEER] = 0.02
    inputs[IN_TORQUE : IN_TORQUE + 4] = 100.0
    inputs[IN_MU : IN_MU + 4] = 1.0
    state = np.array([20.0, 0.2, 0.1, 65.0, 65.0, 64.0, 64.0])
    p = kernel_parameters(default_vehicle())
    rates = compiled(p.vehicle, p.tyre, state, inputs, 2)
    assembly = compiled.inspect_asm(compiled.signatures[0])
    packed = [line for line in assembly.splitlines() if "%ymm" in line or "%zmm" in line]
    assert sum("vdivpd" in line for line in packed) >= 4  # slip ratio, lateral slip, the two atan reductions
    assert any("vsqrtpd" in line for line in packed)
    unit, expected = unit_scratch(), np.empty(STATE_SIZE)
    torque, brake, mu = (inputs[first : first + 4] for first in (IN_TORQUE, IN_BRAKE, IN_MU))
    plant_derivative(p.vehicle, p.tyre, state, inputs[IN_STEER], torque, brake, mu, unit, expected)
    assert np.array_equal(rates, expected)

