"""The peer baseline: a linear single-track Kalman filter (states vy, r; measurements r, ay).

The classic bicycle model with constant cornering stiffnesses ``C_f, C_r`` [N/rad] (by
default the slopes of the vehicle's lateral curves at zero slip times the static axle loads)
and the speed taken from the wheel speeds (``R mean(omega_i)``)::

    d vy/dt = -(C_f + C_r)/(m vx) vy - (vx + (C_f lf - C_r lr)/(m vx)) r + C_f/m delta
    d r/dt  = -(C_f lf - C_r lr)/(I_z vx) vy - (C_f lf^2 + C_r lr^2)/(I_z vx) r + C_f lf/I_z delta
    ay      = -(C_f + C_r)/(m vx) vy - (C_f lf - C_r lr)/(m vx) r + C_f/m delta

discretised by Euler over each sample step, with the generic steps of
:mod:`vestim.estimators.kalman` (Joseph form).  Its vx estimate is the wheel-speed speed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit

from vestim.constants import GRAVITY
from vestim.estimators.base import EstimateResult
from vestim.estimators.kalman import ekf_predict, ekf_update
from vestim.estimators.registry import Estimator, register
from vestim.layout import M_AY, M_OMEGA, M_STEER, M_YAW_RATE
from vestim.physics.params import Vehicle

#: The name the linear single-track KF is registered under.
NAME = "linear_kf"
#: Grid of noise settings tried on the fit part of a drive: process (vy, r), ay noise.
TUNING_GRID = {"process_vy": (0.1, 0.5, 2.0), "process_r": (0.05, 0.2, 1.0), "measurement_ay": (0.3, 1.0, 3.0)}

#: Below this speed [m/s] the model's 1/vx terms are held at this speed.
MIN_SPEED = 2.0


@dataclass(frozen=True)
class LinearTuning:
    """Noise of the linear single-track filter (SI)."""

    process: tuple[float, float] = (0.5, 0.1)  # vy [m/s^2/sqrt(Hz)], r [rad/s^2/sqrt(Hz)]
    measurement: tuple[float, float] = (0.01, 1.0)  # yaw rate [rad/s], ay [m/s^2]
    initial: tuple[float, float] = (1.0, 0.5)  # vy [m/s], r [rad/s]
    stiffness: tuple[float, float] | None = None  # N/rad, front and rear axle; None: from the vehicle's curves


def cornering_stiffness(vehicle: Vehicle) -> tuple[float, float]:
    """Axle cornering stiffnesses [N/rad]: static axle load times the lateral curve's slope at zero."""
    load_front = vehicle.mass * GRAVITY * vehicle.lr / vehicle.wheelbase
    load_rear = vehicle.mass * GRAVITY * vehicle.lf / vehicle.wheelbase
    return load_front * vehicle.tyre_front.lateral.slope_at_zero, load_rear * vehicle.tyre_rear.lateral.slope_at_zero


@njit(cache=True)
def _linear_batch(mass, inertia, lf, lr, stiffness_front, stiffness_rear, radius, q, R, P, times, measurements, out):
    x = np.zeros(2)
    x[1] = measurements[0, M_YAW_RATE]
    H = np.empty((2, 2))
    z = np.empty(2)
    Q_density = np.diag(q * q)
    for k in range(times.shape[0]):
        row = measurements[k]
        speed = max(0.25 * radius * (row[M_OMEGA] + row[M_OMEGA + 1] + row[M_OMEGA + 2] + row[M_OMEGA + 3]), MIN_SPEED)
        a11 = -(stiffness_front + stiffness_rear) / (mass * speed)
        a12 = -speed - (stiffness_front * lf - stiffness_rear * lr) / (mass * speed)
        a21 = -(stiffness_front * lf - stiffness_rear * lr) / (inertia * speed)
        a22 = -(stiffness_front * lf * lf + stiffness_rear * lr * lr) / (inertia * speed)
        if k > 0:
            dt = times[k] - times[k - 1]
            steer = measurements[k - 1, M_STEER]
            F = np.array([[1.0 + dt * a11, dt * a12], [dt * a21, 1.0 + dt * a22]])
            x_next = np.array([
                x[0] + dt * (a11 * x[0] + a12 * x[1] + stiffness_front / mass * steer),
                x[1] + dt * (a21 * x[0] + a22 * x[1] + stiffness_front * lf / inertia * steer),
            ])  # fmt: skip
            x = ekf_predict(x_next, F, P, Q_density * dt)
        H[0, 0], H[0, 1] = 0.0, 1.0  # yaw rate
        H[1, 0], H[1, 1] = a11, a12 + speed  # ay = dvy/dt + vx r
        z[0] = row[M_YAW_RATE]
        z[1] = row[M_AY]
        predicted = H @ x
        predicted[1] += stiffness_front / mass * row[M_STEER]
        x = ekf_update(x, P, z, predicted, H, R)
        out[k, 0] = speed
        out[k, 1] = x[0]
        out[k, 2] = x[1]


def run_linear_kf(vehicle: Vehicle, times, measurements, tuning: LinearTuning = LinearTuning(), stiffness=None, initial=None) -> EstimateResult:
    """The linear single-track KF over a whole log (``initial`` is ignored: it starts at vy = 0, r measured)."""
    times = np.ascontiguousarray(times, dtype=float)
    measurements = np.ascontiguousarray(measurements, dtype=float)
    stiffness = tuning.stiffness if stiffness is None else stiffness
    front, rear = cornering_stiffness(vehicle) if stiffness is None else stiffness
    out = np.empty((times.size, 3))
    _linear_batch(
        vehicle.mass, vehicle.yaw_inertia, vehicle.lf, vehicle.lr, front, rear, vehicle.wheel_radius,
        np.array(tuning.process, dtype=float), np.diag(np.square(tuning.measurement)), np.diag(np.square(tuning.initial)),
        times, measurements, out,
    )  # fmt: skip
    return EstimateResult(estimator=NAME, t=times, vx=out[:, 0], vy=out[:, 1], yaw_rate=out[:, 2])


def tune_linear_kf(vehicle: Vehicle, times, measurements, score, hints: dict) -> LinearTuning:
    """The noise settings of :data:`TUNING_GRID` that give the lowest ``score(result)`` (computed on a fit part).

    ``hints["cornering_stiffness"]``, if given, are the axle stiffnesses [N/rad] fitted on the
    same samples (:func:`vestim.analysis.identify.fit_tyres`).
    """
    best = None
    for process_vy, process_r, measurement_ay in itertools.product(*TUNING_GRID.values()):
        tuning = LinearTuning(process=(process_vy, process_r), measurement=(0.01, measurement_ay), stiffness=hints.get("cornering_stiffness"))
        value = score(run_linear_kf(vehicle, times, measurements, tuning))
        if best is None or value < best[0]:
            best = (value, tuning)
    return best[1]


register(Estimator(
    name=NAME,
    summary="the peer baseline: a linear single-track Kalman filter (states vy, r), its noise chosen on the fit part",
    role="baseline",
    batch=lambda vehicle, times, measurements, options, initial: run_linear_kf(vehicle, times, measurements, options),
    defaults=LinearTuning(),
    estimates=("vy", "yaw_rate"),
    uses_friction=False,
    tune=tune_linear_kf,
))  # fmt: skip
