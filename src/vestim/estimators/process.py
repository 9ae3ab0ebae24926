"""The process and measurement models of the Kalman filters, on the one vehicle model.

State ``x = (vx, vy, r)``.  With the forces of :func:`~vestim.estimators.smo_equations.estimated_forces`
(loads from the measured accelerations, the measured wheel speeds, steer and friction as
inputs, held over a step) and the measured ``a_x, a_y, r_m``::

    d vx/dt = a_x + vy r_m             (eq 39, the SMO's eq 42 without its correction)
    d vy/dt = a_y - vx r_m             (eq 40, the SMO's eq 43 without its correction)
    d r/dt  = M_z(x) / I_z             (eq 41)
    x_next  = x + dt f(x)              (explicit Euler over the sample step)
    h(x)    = (F_x(x) / m, F_y(x) / m, r, v_wheels(x))
    z       = (ax, ay, yaw rate, R mean(omega_i))

The velocities follow the measured accelerations (a kinematic process, as the SMO's), and
the tyre model enters through ``h``, where its error is a measurement noise: on a real car
the model's force error (road bank, roll, a fitted tyre) is large and changes with the
manoeuvre, the accelerometers' is small (docs/compare.md, "The Kalman filters' process", measures
it against the model's forces in the process). The process noise
stands for what the measured accelerations and yaw rate get wrong (noise, bias, the road's bank
and grade); the one correlation this neglects (``a_y`` in the process and in ``z``) the SMO
neglects too.

``v_wheels(x)`` is the mean wheel-frame longitudinal velocity ``V_x,i`` of the four wheel
centres (as the model computes it for the slips, eq 25),
what free-rolling wheels would show: a pseudo-measurement with a loose noise (3 m/s by
default: it is biased by the slip, on `paper` at the true state by 0.61 m/s RMS and up to
1.7 m/s while braking, for seconds at a time) that keeps vx observable when the tyre-force channel is not,
beyond the tyre's peak slip (where its slope has the wrong sign and a linearising filter
would diverge, e.g. from the paper's initial error of -20% on vx).

Jacobians are central differences of these functions (computed, not derived by hand).
Each function is written once, on three numbers (``*_at``, inlined into the filters' cycles);
the array forms (``*_into`` an array the caller owns, or a new array) wrap it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.smo_equations import estimated_forces_at
from vestim.layout import (
    E_VX,
    E_VY,
    E_YAW_RATE,
    ESTIMATE_SIZE,
    FILTER_MEASUREMENT_SIZE,
    M_AX,
    M_AY,
    M_OMEGA,
    M_YAW_RATE,
    WHEEL_COUNT,
    Z_AX,
    Z_AY,
    Z_WHEEL_SPEED,
    Z_YAW_RATE,
)  # fmt: skip
from vestim.physics.model import MASS, UNIT_WHEEL_VX, WHEEL_RADIUS, YAW_INERTIA

#: Central-difference steps of the Jacobians: m/s for vx, vy; rad/s for r.
JACOBIAN_STEPS = (1e-5, 1e-5, 1e-6)


@njit(cache=True, error_model="numpy", inline="always")
def transition_at(vehicle, tyre, vx, vy, yaw_rate, measurement, dt, unit):
    """``x + dt f(x)`` at ``x = (vx, vy, r)``: three numbers (vx, vy from the measured accelerations and yaw rate, r from the model's yaw moment)."""
    _, _, moment_z = estimated_forces_at(vehicle, tyre, vx, vy, yaw_rate, measurement, unit)
    return (
        vx + dt * (measurement[M_AX] + vy * measurement[M_YAW_RATE]),
        vy + dt * (measurement[M_AY] - vx * measurement[M_YAW_RATE]),
        yaw_rate + dt * moment_z / vehicle[YAW_INERTIA],
    )


@njit(cache=True, error_model="numpy", inline="always")
def measure_at(vehicle, tyre, vx, vy, yaw_rate, measurement, unit):
    """``h(x) = (F_x / m, F_y / m, r, v_wheels)`` at ``x = (vx, vy, r)``: four numbers."""
    force_x, force_y, _ = estimated_forces_at(vehicle, tyre, vx, vy, yaw_rate, measurement, unit)  # also V_x,i into unit
    total = 0.0
    for wheel in range(WHEEL_COUNT):
        total += unit[UNIT_WHEEL_VX + wheel]
    return force_x / vehicle[MASS], force_y / vehicle[MASS], yaw_rate, total / WHEEL_COUNT


@njit(cache=True, error_model="numpy", inline="always")
def transition_into(vehicle, tyre, x, measurement, dt, unit, out):
    """:func:`transition_at` of the array ``x`` into ``out`` (which may be ``x``)."""
    out[E_VX], out[E_VY], out[E_YAW_RATE] = transition_at(vehicle, tyre, x[E_VX], x[E_VY], x[E_YAW_RATE], measurement, dt, unit)


@njit(cache=True, error_model="numpy", inline="always")
def measure_into(vehicle, tyre, x, measurement, unit, out):
    """:func:`measure_at` of the array ``x`` into ``out``."""
    out[Z_AX], out[Z_AY], out[Z_YAW_RATE], out[Z_WHEEL_SPEED] = measure_at(vehicle, tyre, x[E_VX], x[E_VY], x[E_YAW_RATE], measurement, unit)


@njit(cache=True, error_model="numpy")
def transition(vehicle, tyre, x, measurement, dt, unit):
    """``x + dt f(x)``, a new array."""
    out = np.empty(ESTIMATE_SIZE)
    transition_into(vehicle, tyre, x, measurement, dt, unit, out)
    return out


@njit(cache=True, error_model="numpy")
def measure(vehicle, tyre, x, measurement, unit):
    """``h(x) = (F_x / m, F_y / m, r, v_wheels)``, a new array."""
    out = np.empty(FILTER_MEASUREMENT_SIZE)
    measure_into(vehicle, tyre, x, measurement, unit, out)
    return out


@njit(cache=True, error_model="numpy", inline="always")
def measured_into(vehicle, measurement, z):
    """The measurement vector ``z`` of a measurement row, into ``z``."""
    z[Z_AX] = measurement[M_AX]
    z[Z_AY] = measurement[M_AY]
    z[Z_YAW_RATE] = measurement[M_YAW_RATE]
    z[Z_WHEEL_SPEED] = 0.25 * vehicle[WHEEL_RADIUS] * (measurement[M_OMEGA] + measurement[M_OMEGA + 1] + measurement[M_OMEGA + 2] + measurement[M_OMEGA + 3])


@njit(cache=True, error_model="numpy")
def measured(vehicle, measurement):
    """The measurement vector ``z`` of a measurement row."""
    z = np.empty(FILTER_MEASUREMENT_SIZE)
    measured_into(vehicle, measurement, z)
    return z


@njit(cache=True, error_model="numpy", inline="always")
def _shifted(x, column, step):
    """``x`` with entry ``column`` moved by ``step``, as three numbers."""
    vx, vy, yaw_rate = x[E_VX], x[E_VY], x[E_YAW_RATE]
    if column == E_VX:
        vx += step
    elif column == E_VY:
        vy += step
    else:
        yaw_rate += step
    return vx, vy, yaw_rate


@njit(cache=True, error_model="numpy", inline="always")
def transition_jacobian_into(vehicle, tyre, x, measurement, dt, unit, F):
    """``dx_next/dx`` by central differences, into ``F`` (3, 3)."""
    for column in range(ESTIMATE_SIZE):
        step = JACOBIAN_STEPS[column]
        vx, vy, yaw_rate = _shifted(x, column, step)
        plus = transition_at(vehicle, tyre, vx, vy, yaw_rate, measurement, dt, unit)
        vx, vy, yaw_rate = _shifted(x, column, -step)
        minus = transition_at(vehicle, tyre, vx, vy, yaw_rate, measurement, dt, unit)
        F[E_VX, column] = (plus[0] - minus[0]) / (2.0 * step)
        F[E_VY, column] = (plus[1] - minus[1]) / (2.0 * step)
        F[E_YAW_RATE, column] = (plus[2] - minus[2]) / (2.0 * step)


@njit(cache=True, error_model="numpy", inline="always")
def measurement_jacobian_into(vehicle, tyre, x, measurement, unit, H):
    """``dh/dx`` by central differences, into ``H`` (4, 3)."""
    for column in range(ESTIMATE_SIZE):
        step = JACOBIAN_STEPS[column]
        vx, vy, yaw_rate = _shifted(x, column, step)
        plus = measure_at(vehicle, tyre, vx, vy, yaw_rate, measurement, unit)
        vx, vy, yaw_rate = _shifted(x, column, -step)
        minus = measure_at(vehicle, tyre, vx, vy, yaw_rate, measurement, unit)
        H[Z_AX, column] = (plus[0] - minus[0]) / (2.0 * step)
        H[Z_AY, column] = (plus[1] - minus[1]) / (2.0 * step)
        H[Z_YAW_RATE, column] = (plus[2] - minus[2]) / (2.0 * step)
        H[Z_WHEEL_SPEED, column] = (plus[3] - minus[3]) / (2.0 * step)


@njit(cache=True, error_model="numpy")
def transition_jacobian(vehicle, tyre, x, measurement, dt, unit):
    """``dx_next/dx`` by central differences, a new (3, 3) array."""
    F = np.empty((ESTIMATE_SIZE, ESTIMATE_SIZE))
    transition_jacobian_into(vehicle, tyre, x, measurement, dt, unit, F)
    return F


@njit(cache=True, error_model="numpy")
def measurement_jacobian(vehicle, tyre, x, measurement, unit):
    """``dh/dx`` by central differences, a new (4, 3) array."""
    H = np.empty((FILTER_MEASUREMENT_SIZE, ESTIMATE_SIZE))
    measurement_jacobian_into(vehicle, tyre, x, measurement, unit, H)
    return H
