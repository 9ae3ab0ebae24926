"""Combined slip (vestim.physics.combined_slip): each force weighted by the other slip, the slip-induced lateral force.

Invariants, not the formula again: pure slip where the other slip is zero, grip taken from each
force, the induced force odd in the slip ratio and bounded by its peak, linear in the friction,
mirror symmetric without the induced force, compiled equal to Python, and the coefficients
checked at the boundary.
"""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.errors import ParameterError
from vestim.layout import S_OMEGA
from vestim.physics.combined_slip import CombinedSlip, combined_slip_forces
from vestim.physics.model import LAT_D, UNIT_BODY_X, UNIT_BODY_Y, UNIT_TYRE_LONG, kernel_parameters, tyre_forces_per_load, unit_forces, unit_scratch

#: CommonRoad vehicle 2's PAC2002 coefficients (commonroad-vehicle-models, parameters_vehicle2).
COMBINED = dict(r_bx1=13.276, r_bx2=-13.778, r_cx1=1.2568, r_ex1=0.65225, r_by1=7.1433, r_by2=9.1916, r_cy1=1.0719, r_ey1=-0.27572,
                r_vy1=-0.027825, r_vy4=12.12, r_vy5=1.9, r_vy6=-10.704)  # fmt: skip
#: A chassis state and wheel spins with every wheel slipping both ways.
STATE = (22.0, 0.4, 0.3, np.array([70.0, 68.0, 75.0, 77.0]), 0.05)

states = st.tuples(st.floats(-40, 40), st.floats(-5, 5), st.floats(-1.5, 1.5), *[st.floats(-150, 150)] * 4)


@pytest.fixture(scope="module")
def params(vehicle):
    return kernel_parameters(vehicle)


def _combined(vehicle, **changes):
    return kernel_parameters(vehicle.replace(combined_slip=CombinedSlip(**{**COMBINED, **changes})))


def _weighted(params, tyre, wheel, slip_ratio, lateral_slip, mu=1.0):
    """The pure-slip forces per load of ``wheel`` and the same weighted with ``tyre``'s combined slip."""
    pure = tyre_forces_per_load(params.tyre, wheel, slip_ratio, lateral_slip, mu)
    return pure, combined_slip_forces(tyre, slip_ratio, lateral_slip, mu * params.tyre[LAT_D + wheel], *pure)


def test_each_force_is_pure_where_the_other_slip_is_zero(vehicle, params):
    combined = _combined(vehicle).tyre
    for slip in (-0.3, -0.05, 0.02, 0.15, 0.6):
        pure, weighted = _weighted(params, combined, 2, slip, 0.0, 0.9)
        assert weighted[0] == pure[0]  # G_x(0) = 1
        pure, weighted = _weighted(params, combined, 2, 0.0, slip, 0.9)
        assert weighted[1] == pure[1]  # G_y(0) = 1 and S_vy(0) = 0


def test_each_force_loses_grip_and_the_induced_force_is_odd_in_the_slip_ratio(vehicle, params):
    combined, no_induced = _combined(vehicle).tyre, _combined(vehicle, r_vy1=0.0).tyre
    induced_peak = abs(COMBINED["r_vy1"]) * params.tyre[LAT_D]
    for slip_ratio in (-0.3, -0.1, -0.05, -0.01, 0.01, 0.05, 0.1, 0.3):
        for lateral_slip in (-0.3, -0.05, 0.01, 0.1):
            pure, weighted = _weighted(params, no_induced, 0, slip_ratio, lateral_slip)
            assert abs(weighted[0]) < abs(pure[0]) and abs(weighted[1]) < abs(pure[1])
            assert np.sign(weighted).tolist() == np.sign(pure).tolist()
            induced = _weighted(params, combined, 0, slip_ratio, lateral_slip)[1][1] - weighted[1]
            induced_mirrored = _weighted(params, combined, 0, -slip_ratio, lateral_slip)[1][1] - _weighted(params, no_induced, 0, -slip_ratio, lateral_slip)[1][1]
            assert induced != 0.0 and induced == pytest.approx(-induced_mirrored, rel=1e-12)
            assert abs(induced) <= induced_peak * (1 + 1e-12)  # at most r_vy1 mu_y


def test_the_forces_stay_linear_in_the_friction(vehicle):
    # the friction law fits theta on M_z(theta mu) = theta M_z(mu): every force must stay linear in mu
    combined = _combined(vehicle)
    vx, vy, yaw_rate, omega, steer = STATE
    full, half = unit_scratch(), unit_scratch()
    unit_forces(combined.vehicle, combined.tyre, vx, vy, yaw_rate, omega, steer, np.full(4, 1.0), full)
    unit_forces(combined.vehicle, combined.tyre, vx, vy, yaw_rate, omega, steer, np.full(4, 0.5), half)
    for block in (UNIT_TYRE_LONG, UNIT_BODY_X, UNIT_BODY_Y):
        assert np.allclose(half[block : block + 4], full[block : block + 4] / 2, rtol=1e-12, atol=0.0)


def test_without_the_induced_force_the_forces_mirror(vehicle):
    # left and right swapped, vy, r and steer negated; the induced force points one way on all four tyres
    # (as the PAC2002 data give it), so it is left out here
    p = _combined(vehicle, r_vy1=0.0)
    vx, vy, yaw_rate, omega, steer = STATE
    swap = [1, 0, 3, 2]
    unit, mirrored = unit_scratch(), unit_scratch()
    unit_forces(p.vehicle, p.tyre, vx, vy, yaw_rate, omega, steer, np.full(4, 1.0), unit)
    unit_forces(p.vehicle, p.tyre, vx, -vy, -yaw_rate, omega[swap], -steer, np.full(4, 1.0), mirrored)
    assert np.allclose(mirrored[UNIT_BODY_X : UNIT_BODY_X + 4][swap], unit[UNIT_BODY_X : UNIT_BODY_X + 4], rtol=1e-12, atol=1e-15)
    assert np.allclose(mirrored[UNIT_BODY_Y : UNIT_BODY_Y + 4][swap], -unit[UNIT_BODY_Y : UNIT_BODY_Y + 4], rtol=1e-12, atol=1e-15)
    assert not np.allclose(unit[UNIT_BODY_Y : UNIT_BODY_Y + 4], kernel_forces(vehicle, STATE)[UNIT_BODY_Y : UNIT_BODY_Y + 4])  # it is not pure slip


def kernel_forces(vehicle, state):
    p = kernel_parameters(vehicle)
    vx, vy, yaw_rate, omega, steer = state
    unit = unit_scratch()
    unit_forces(p.vehicle, p.tyre, vx, vy, yaw_rate, omega, steer, np.full(4, 1.0), unit)
    return unit


@settings(max_examples=100, deadline=None, derandomize=True)
@given(states, st.floats(-0.6, 0.6), st.lists(st.floats(0.1, 1.2), min_size=4, max_size=4))
def test_the_compiled_forces_equal_their_python_and_never_exceed_the_pure_traction(vehicle, state, steer, mu):
    p, pure = _combined(vehicle), kernel_parameters(vehicle)
    state, mu = np.array(state), np.array(mu)
    compiled, python, pure_unit = unit_scratch(), unit_scratch(), unit_scratch()
    unit_forces(p.vehicle, p.tyre, state[0], state[1], state[2], state[S_OMEGA:], steer, mu, compiled)
    unit_forces.py_func(p.vehicle, p.tyre, state[0], state[1], state[2], state[S_OMEGA:], steer, mu, python)
    assert np.allclose(compiled, python, rtol=1e-12, atol=1e-14)
    unit_forces(pure.vehicle, pure.tyre, state[0], state[1], state[2], state[S_OMEGA:], steer, mu, pure_unit)
    assert np.all(np.abs(compiled[UNIT_TYRE_LONG : UNIT_TYRE_LONG + 4]) <= np.abs(pure_unit[UNIT_TYRE_LONG : UNIT_TYRE_LONG + 4]) + 1e-15)


@pytest.mark.parametrize(
    "changes, message",
    [({"r_cx1": 3.0}, "r_cx1 must be in (0, 2.5]"), ({"r_cy1": 0.0}, "r_cy1 must be in (0, 2.5]"), ({"r_bx1": -1.0}, "r_bx1 must be >= 0"),
     ({"r_ey1": 1.2}, "r_ey1 must be <= 1"), ({"r_vy5": 3.0}, "r_vy5 must be within +-2.5"), ({"r_by2": float("nan")}, "r_by2 must be a finite number")],
)  # fmt: skip
def test_coefficients_out_of_range_are_refused_by_name(changes, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        CombinedSlip(**{**COMBINED, **changes})
