"""Extended Kalman filter on the one vehicle model (baseline for the SMO).

State, process and measurement models: :mod:`vestim.estimators.process`.  Each sample:
predict from the previous sample with its inputs held, then update with this sample's
``(ax, ay, yaw rate)`` in Joseph form (the covariance stays symmetric positive definite).
A sample with a NaN or inf is not used; the guard (:mod:`vestim.estimators.guard`) keeps the
state finite and bounded and the covariance positive definite.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateResult, batch_inputs
from vestim.estimators.guard import (
    FLAG_COVARIANCE_RESET,
    FLAG_SKIPPED,
    is_positive_definite,
    plausible,
    status_labels,
)
from vestim.estimators.kalman import ekf_predict, ekf_update
from vestim.estimators.process import (
    measure,
    measured,
    measurement_jacobian,
    transition,
    transition_jacobian,
)
from vestim.estimators.registry import Estimator, register
from vestim.estimators.streaming import KalmanStreaming, guard_kalman
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import E_VX, E_VY, E_YAW_RATE
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import Vehicle

#: The name the EKF is registered under.
NAME = "ekf"


@njit(cache=True)
def ekf_predict_step(vehicle, tyre, Q_density, x, P, previous, dt, unit):
    """EKF prediction over ``dt`` with the inputs of ``previous`` held; returns x, P in place."""
    if dt > 0.0:
        F = transition_jacobian(vehicle, tyre, x, previous, dt, unit)  # F = df/dx
        x = ekf_predict(transition(vehicle, tyre, x, previous, dt, unit), F, P, Q_density * dt)  # x = f(x), P = F P F' + Q
    return x


@njit(cache=True)
def ekf_update_step(vehicle, tyre, R, x, P, current, unit):
    """EKF update with the measurement of ``current``; returns x, P in place."""
    H = measurement_jacobian(vehicle, tyre, x, current, unit)  # H = dh/dx
    return ekf_update(x, P, measured(vehicle, current), measure(vehicle, tyre, x, current, unit), H, R)  # Joseph update


@njit(cache=True)
def ekf_step(vehicle, tyre, Q_density, R, x, P, previous, current, dt, unit):
    """One EKF cycle from the previous sample (inputs ``previous``) to ``current``; returns x, P in place."""
    x = ekf_predict_step(vehicle, tyre, Q_density, x, P, previous, dt, unit)
    return ekf_update_step(vehicle, tyre, R, x, P, current, unit)


@njit(cache=True)
def guarded_ekf_step(vehicle, tyre, Q_density, R, x, P, P0, previous, current, dt, unit):
    """:func:`ekf_step` within the rules of :mod:`vestim.estimators.guard`: returns ``(x, flags)``.

    The state and covariance are checked after the prediction and after the update.
    """
    flags = 0
    if not is_positive_definite(P):
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    x = ekf_predict_step(vehicle, tyre, Q_density, x, P, previous, dt, unit)
    flags |= guard_kalman(x, P, P0, current, vehicle)
    if not is_positive_definite(P):
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    x = ekf_update_step(vehicle, tyre, R, x, P, current, unit)
    return x, flags | guard_kalman(x, P, P0, current, vehicle)


@njit(cache=True)
def _ekf_batch(vehicle, tyre, Q_density, R, times, measurements, x, P, out, flags):
    unit = unit_scratch()
    P0 = P.copy()
    last = -1  # the last sample used: its inputs drive the prediction to the next one
    for k in range(times.shape[0]):
        if not plausible(measurements[k]):
            flags[k] = FLAG_SKIPPED  # not used: the estimate and covariance are held
        else:
            dt = times[k] - times[last] if last >= 0 else 0.0
            x, flags[k] = guarded_ekf_step(vehicle, tyre, Q_density, R, x, P, P0, measurements[max(last, 0)], measurements[k], dt, unit)
            last = k
        out[k] = x


def run_ekf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None) -> EstimateResult:
    """The EKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    times, measurements, x, out = batch_inputs(vehicle, times, measurements, initial)
    params = kernel_parameters(vehicle)
    flags = np.zeros(times.shape[0], dtype=np.uint8)
    _ekf_batch(params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance(), times, measurements, x, tuning.initial_covariance(), out, flags)
    return EstimateResult(estimator=NAME, t=times, vx=out[:, E_VX], vy=out[:, E_VY], yaw_rate=out[:, E_YAW_RATE], status=status_labels(flags))


class ExtendedKalmanFilter(KalmanStreaming):
    """The EKF for streaming use: ``step(sample)`` returns the filtered estimate at ``sample.t``."""

    def __init__(self, vehicle: Vehicle, tuning: KalmanTuning = DEFAULT_TUNING, initial=None):
        super().__init__(vehicle, tuning, initial)

    def _cycle(self, previous, current, dt):
        p = self._params
        return guarded_ekf_step(p.vehicle, p.tyre, self._Q_density, self._R, self._x, self._P, self._P0, previous, current, dt, self._unit)


register(Estimator(
    name=NAME,
    summary="an extended Kalman filter on the same model (the Jacobians by central differences)",
    role="estimator",
    batch=run_ekf,
    defaults=DEFAULT_TUNING,
    streaming=ExtendedKalmanFilter,
))  # fmt: skip

__all__ = ["NAME", "ExtendedKalmanFilter", "ekf_step", "guarded_ekf_step", "run_ekf"]
