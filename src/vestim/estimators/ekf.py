"""Extended Kalman filter on the one vehicle model (baseline for the SMO).

State, process and measurement models: :mod:`vestim.estimators.process`.  Each sample:
predict from the previous sample with its inputs held, then update with this sample's
``(ax, ay, yaw rate)`` in Joseph form (the covariance stays symmetric positive definite).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateResult, batch_inputs
from vestim.estimators.kalman import ekf_predict, ekf_update
from vestim.estimators.process import measure, measured, measurement_jacobian, transition, transition_jacobian
from vestim.estimators.streaming import KalmanStreaming
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.model import UNIT_SIZE, kernel_parameters
from vestim.params import Vehicle


@njit(cache=True)
def ekf_step(vehicle, tyre, Q_density, R, x, P, previous, current, dt, unit):
    """One EKF cycle from the previous sample (inputs ``previous``) to ``current``; returns x, P in place."""
    if dt > 0.0:
        F = transition_jacobian(vehicle, tyre, x, previous, dt, unit)  # F = df/dx
        x = ekf_predict(transition(vehicle, tyre, x, previous, dt, unit), F, P, Q_density * dt)  # x = f(x), P = F P F' + Q
    H = measurement_jacobian(vehicle, tyre, x, current, unit)  # H = dh/dx
    return ekf_update(x, P, measured(vehicle, current), measure(vehicle, tyre, x, current, unit), H, R)  # Joseph update


@njit(cache=True)
def _ekf_batch(vehicle, tyre, Q_density, R, times, measurements, x, P, out):
    unit = np.empty((4, UNIT_SIZE))
    for k in range(times.shape[0]):
        dt = times[k] - times[k - 1] if k > 0 else 0.0
        x = ekf_step(vehicle, tyre, Q_density, R, x, P, measurements[k - 1] if k > 0 else measurements[0], measurements[k], dt, unit)
        out[k] = x


def run_ekf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None) -> EstimateResult:
    """The EKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    times, measurements, x, out = batch_inputs(vehicle, times, measurements, initial)
    params = kernel_parameters(vehicle)
    _ekf_batch(params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance(), times, measurements, x, tuning.initial_covariance(), out)
    return EstimateResult(estimator="ekf", t=times, vx=out[:, 0], vy=out[:, 1], yaw_rate=out[:, 2])


class ExtendedKalmanFilter(KalmanStreaming):
    """The EKF for streaming use: ``step(sample)`` returns the filtered estimate at ``sample.t``."""

    def __init__(self, vehicle: Vehicle, tuning: KalmanTuning = DEFAULT_TUNING, initial=None):
        super().__init__(vehicle, tuning, initial)

    def _cycle(self, previous, current, dt):
        p = self._params
        return ekf_step(p.vehicle, p.tyre, self._Q_density, self._R, self._x, self._P, previous, current, dt, self._unit)


__all__ = ["ExtendedKalmanFilter", "ekf_step", "run_ekf"]
