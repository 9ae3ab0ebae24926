"""Trivial references every comparison shows, and a warning example.

- ``wheel_speed_vx``: vx as free-rolling wheels would give it, the mean of ``omega_i R``;
- ``zero_vy``: vy = 0 (no sideslip at all);
- ``open_loop``: ax and ay integrated open loop (``dvx/dt = ax + vy r``,
  ``dvy/dt = ay - vx r`` with the measured yaw rate) from the initial state: it drifts
  without bound with any sensor bias or noise, which is why observers exist.
All take the measured yaw rate as their yaw rate.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateResult, check_initial, initial_from_measurement
from vestim.estimators.registry import Estimator, register
from vestim.layout import M_AX, M_AY, M_OMEGA, M_YAW_RATE
from vestim.physics.params import Vehicle

#: The names the references are registered under.
WHEEL_SPEED_VX = "wheel_speed_vx"
ZERO_VY = "zero_vy"
OPEN_LOOP = "open_loop"


def wheel_speed_reference(vehicle: Vehicle, times, measurements) -> EstimateResult:
    """vx = mean wheel speed x R, vy = 0, r measured."""
    measurements = np.asarray(measurements, dtype=float)
    vx = measurements[:, M_OMEGA : M_OMEGA + 4].mean(axis=1) * vehicle.wheel_radius
    return EstimateResult(estimator=WHEEL_SPEED_VX, t=np.asarray(times, dtype=float), vx=vx, vy=np.zeros_like(vx), yaw_rate=measurements[:, M_YAW_RATE].copy())


def zero_vy_reference(vehicle: Vehicle, times, measurements) -> EstimateResult:
    """The vy = 0 reference (vx and r as :func:`wheel_speed_reference`)."""
    result = wheel_speed_reference(vehicle, times, measurements)
    return EstimateResult(estimator=ZERO_VY, t=result.t, vx=result.vx, vy=result.vy, yaw_rate=result.yaw_rate)


@njit(cache=True)
def _integrate(times, measurements, state, out):
    for k in range(times.shape[0]):
        out[k, 0] = state[0]
        out[k, 1] = state[1]
        if k + 1 < times.shape[0]:
            dt = times[k + 1] - times[k]
            r = measurements[k, M_YAW_RATE]
            vx, vy = state[0], state[1]
            state[0] = vx + dt * (measurements[k, M_AX] + vy * r)
            state[1] = vy + dt * (measurements[k, M_AY] - vx * r)


def open_loop_reference(vehicle: Vehicle, times, measurements, initial=None) -> EstimateResult:
    """ax, ay integrated open loop from the initial state (a warning example)."""
    times = np.ascontiguousarray(times, dtype=float)
    measurements = np.ascontiguousarray(measurements, dtype=float)
    start = initial_from_measurement(measurements[0], vehicle.wheel_radius) if initial is None else check_initial(initial)
    out = np.empty((times.size, 2))
    _integrate(times, measurements, start[:2].copy(), out)
    return EstimateResult(estimator=OPEN_LOOP, t=times, vx=out[:, 0], vy=out[:, 1], yaw_rate=measurements[:, M_YAW_RATE].copy())


register(Estimator(
    name=WHEEL_SPEED_VX, summary="vx = mean wheel speed x R (free-rolling wheels)", role="reference",
    batch=lambda vehicle, times, measurements, options, initial: wheel_speed_reference(vehicle, times, measurements),
    estimates=("vx",), uses_friction=False,
))  # fmt: skip
register(Estimator(
    name=ZERO_VY, summary="vy = 0 (no sideslip at all)", role="reference",
    batch=lambda vehicle, times, measurements, options, initial: zero_vy_reference(vehicle, times, measurements),
    estimates=("vy",), uses_friction=False,
))  # fmt: skip
register(Estimator(
    name=OPEN_LOOP, summary="ax, ay integrated open loop (drifts with any sensor bias)", role="reference",
    batch=lambda vehicle, times, measurements, options, initial: open_loop_reference(vehicle, times, measurements, initial),
    estimates=("vx", "vy"), uses_friction=False,
))  # fmt: skip
