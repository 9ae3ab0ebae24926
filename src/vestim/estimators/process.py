"""The process and measurement models of the Kalman filters, on the one vehicle model.

State ``x = (vx, vy, r)``.  With the forces of :func:`~vestim.estimators.smo.estimated_forces`
(loads from the measured accelerations, the measured wheel speeds, steer and friction as
inputs, held over a step)::

    d vx/dt = F_x(x) / m + vy r        (eq 39 with a_x = F_x / m)
    d vy/dt = F_y(x) / m - vx r        (eq 40)
    d r/dt  = M_z(x) / I_z             (eq 41)
    x_next  = x + dt f(x)              (explicit Euler over the sample step)
    h(x)    = (F_x(x) / m, F_y(x) / m, r, v_wheels(x))
    z       = (ax, ay, yaw rate, R mean(omega_i))

``v_wheels(x)`` is the mean wheel-frame longitudinal velocity ``V_x,i`` of the four wheel
centres (as the model computes it for the slips, eq 25),
what free-rolling wheels would show: a pseudo-measurement with a loose noise (about 1 m/s,
it is biased by the slip) that keeps vx observable when the tyre-force channel is not,
beyond the tyre's peak slip (where its slope has the wrong sign and a linearising filter
would diverge, e.g. from the paper's initial error of -20% on vx).

Jacobians are central differences of these functions (computed, not derived by hand).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.smo import estimated_forces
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


@njit(cache=True, error_model="numpy")
def transition(vehicle, tyre, x, measurement, dt, unit):
    """``x + dt f(x)``, a new array."""
    force_x, force_y, moment_z = estimated_forces(vehicle, tyre, x, measurement, unit)
    out = np.empty(ESTIMATE_SIZE)
    out[E_VX] = x[E_VX] + dt * (force_x / vehicle[MASS] + x[E_VY] * x[E_YAW_RATE])
    out[E_VY] = x[E_VY] + dt * (force_y / vehicle[MASS] - x[E_VX] * x[E_YAW_RATE])
    out[E_YAW_RATE] = x[E_YAW_RATE] + dt * moment_z / vehicle[YAW_INERTIA]
    return out


@njit(cache=True, error_model="numpy")
def measure(vehicle, tyre, x, measurement, unit):
    """``h(x) = (F_x / m, F_y / m, r, v_wheels)``, a new array."""
    force_x, force_y, _ = estimated_forces(vehicle, tyre, x, measurement, unit)  # also V_x,i into unit
    out = np.empty(FILTER_MEASUREMENT_SIZE)
    out[Z_AX] = force_x / vehicle[MASS]
    out[Z_AY] = force_y / vehicle[MASS]
    out[Z_YAW_RATE] = x[E_YAW_RATE]
    total = 0.0
    for wheel in range(WHEEL_COUNT):
        total += unit[UNIT_WHEEL_VX + wheel]
    out[Z_WHEEL_SPEED] = total / WHEEL_COUNT
    return out


@njit(cache=True, error_model="numpy")
def measured(vehicle, measurement):
    """The measurement vector ``z`` of a measurement row."""
    z = np.empty(FILTER_MEASUREMENT_SIZE)
    z[Z_AX] = measurement[M_AX]
    z[Z_AY] = measurement[M_AY]
    z[Z_YAW_RATE] = measurement[M_YAW_RATE]
    z[Z_WHEEL_SPEED] = 0.25 * vehicle[WHEEL_RADIUS] * (measurement[M_OMEGA] + measurement[M_OMEGA + 1] + measurement[M_OMEGA + 2] + measurement[M_OMEGA + 3])
    return z


@njit(cache=True, error_model="numpy")
def transition_jacobian(vehicle, tyre, x, measurement, dt, unit):
    """``dx_next/dx`` by central differences."""
    F = np.empty((ESTIMATE_SIZE, ESTIMATE_SIZE))
    shifted = x.copy()
    for column in range(ESTIMATE_SIZE):
        step = JACOBIAN_STEPS[column]
        shifted[column] = x[column] + step
        plus = transition(vehicle, tyre, shifted, measurement, dt, unit)
        shifted[column] = x[column] - step
        minus = transition(vehicle, tyre, shifted, measurement, dt, unit)
        shifted[column] = x[column]
        for row in range(ESTIMATE_SIZE):
            F[row, column] = (plus[row] - minus[row]) / (2.0 * step)
    return F


@njit(cache=True, error_model="numpy")
def measurement_jacobian(vehicle, tyre, x, measurement, unit):
    """``dh/dx`` by central differences."""
    H = np.empty((FILTER_MEASUREMENT_SIZE, ESTIMATE_SIZE))
    shifted = x.copy()
    for column in range(ESTIMATE_SIZE):
        step = JACOBIAN_STEPS[column]
        shifted[column] = x[column] + step
        plus = measure(vehicle, tyre, shifted, measurement, unit)
        shifted[column] = x[column] - step
        minus = measure(vehicle, tyre, shifted, measurement, unit)
        shifted[column] = x[column]
        for row in range(FILTER_MEASUREMENT_SIZE):
            H[row, column] = (plus[row] - minus[row]) / (2.0 * step)
    return H
