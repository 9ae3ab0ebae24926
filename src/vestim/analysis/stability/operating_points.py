"""Operating points of a stability analysis: truth states and the measurements the observer reads there."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.analysis.stability.envelope import Envelope
from vestim.layout import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE, WHEEL_COUNT
from vestim.physics.model import (
    WHEEL_RADIUS,
    WHEEL_STEER,
    consistent_accelerations,
    kernel_parameters,
    unit_forces,
    unit_scratch,
    wheel_frame_velocity,
)
from vestim.physics.params import Vehicle


def operating_points(vehicle: Vehicle, speed, steer, alpha_front, alpha_rear, slip, mu):
    """Truth states ``(n, 3)`` and measurement rows ``(n, MEASUREMENT_SIZE)`` from envelope coordinates.

    ``speed, steer, alpha_front, alpha_rear`` are arrays (n,) [m/s, rad, rad, rad];
    ``slip`` and ``mu`` arrays (n, 4).  ``vy, r`` follow from the small-angle relations
    ``alpha_f = delta - (vy + r lf)/vx``, ``alpha_r = -(vy - r lr)/vx``, the wheel speeds
    from the slips, the CG accelerations from the plant's forces there.
    """
    params = kernel_parameters(vehicle)
    front_lateral = (steer - alpha_front) * speed  # vy + r lf
    rear_lateral = -alpha_rear * speed  # vy - r lr
    yaw_rate = (front_lateral - rear_lateral) / vehicle.wheelbase
    vy = rear_lateral + yaw_rate * vehicle.lr
    count = speed.shape[0]
    states = np.ascontiguousarray(np.column_stack((speed, vy, yaw_rate)))
    rows = np.zeros((count, MEASUREMENT_SIZE))
    rows[:, M_YAW_RATE] = yaw_rate
    rows[:, M_STEER] = steer
    rows[:, M_MU : M_MU + 4] = mu
    _fill_wheel_speeds(params.vehicle, states, slip, rows)
    _fill_accelerations(params.vehicle, params.tyre, states, rows)
    return states, rows


def sample_operating_points(vehicle: Vehicle, envelope: Envelope, count: int, rng: np.random.Generator):
    """Random truth states and measurement rows inside the envelope (see :func:`operating_points`)."""
    return operating_points(
        vehicle,
        speed=rng.uniform(*envelope.speed, count),
        steer=rng.uniform(*envelope.steer, count),
        alpha_front=rng.uniform(*envelope.slip_angle, count),
        alpha_rear=rng.uniform(*envelope.slip_angle, count),
        slip=rng.uniform(*envelope.slip_ratio, (count, 4)),
        mu=rng.uniform(*envelope.mu, (count, 4)),
    )


def sample_errors(envelope: Envelope, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random estimation errors ``x - x_hat`` (count, 3), uniform in the envelope's error box."""
    bounds = np.array([envelope.error_vx, envelope.error_vy, envelope.error_yaw_rate])
    return rng.uniform(-1.0, 1.0, (count, 3)) * bounds


@njit(cache=True, error_model="numpy")
def _fill_wheel_speeds(vehicle, states, slip, rows):
    """Wheel spin rates ``omega_i = (1 + s_i) V_x,i / R`` (eq 23 solved for omega) into ``rows``.

    ``V_x,i`` is the wheel-frame velocity of the model (:func:`~vestim.physics.model.wheel_frame_velocity`,
    eq 25) at the truth state, each wheel turned by ``vehicle[WHEEL_STEER + i]`` times the
    steer angle already in ``rows``.
    """
    wheel_radius = vehicle[WHEEL_RADIUS]
    for k in range(states.shape[0]):
        steer = rows[k, M_STEER]
        for wheel in range(WHEEL_COUNT):
            wheel_steer = vehicle[WHEEL_STEER + wheel] * steer
            v_wheel_x, _ = wheel_frame_velocity(vehicle, wheel, states[k, 0], states[k, 1], states[k, 2], math.cos(wheel_steer), math.sin(wheel_steer))
            rows[k, M_OMEGA + wheel] = (1.0 + slip[k, wheel]) * v_wheel_x / wheel_radius


@njit(cache=True, error_model="numpy")
def _fill_accelerations(vehicle, tyre, states, rows):
    """The CG accelerations the plant has at each truth state (loads consistent with forces)."""
    unit = unit_scratch()
    for k in range(states.shape[0]):
        row = rows[k]
        unit_forces(vehicle, tyre, states[k, 0], states[k, 1], states[k, 2], row[M_OMEGA : M_OMEGA + 4], row[M_STEER], row[M_MU : M_MU + 4], unit)
        ax, ay = consistent_accelerations(vehicle, unit)
        row[M_AX] = ax
        row[M_AY] = ay
