"""Unscented Kalman filter on the one vehicle model (baseline for the SMO).

Van der Merwe's scaled sigma points; after the prediction the sigma points are drawn again
from the predicted mean and covariance (process noise included) for the measurement update.
That is what filterpy's ``UnscentedKalmanFilter`` does, and ours equals it to rounding on the
same model and tuning (``tests/test_ukf.py``); on a linear model it is exactly the Kalman
filter, as the EKF is (``tests/test_kalman.py``).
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
from vestim.estimators.kalman import (
    merwe_sigma_points,
    merwe_weights,
    ukf_update,
    unscented_transform,
)
from vestim.estimators.process import measure, measured, transition
from vestim.estimators.registry import Estimator, register
from vestim.estimators.streaming import KalmanStreaming, guard_kalman
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import Vehicle

#: The name the UKF is registered under.
NAME = "ukf"


@njit(cache=True)
def ukf_step(vehicle, tyre, Q_density, R, weights, x, P, previous, current, dt, unit):
    """One UKF cycle from the previous sample (inputs ``previous``) to ``current``; returns x, P in place."""
    x, _ = _ukf_cycle(vehicle, tyre, Q_density, R, weights, x, P, P, previous, current, dt, unit, False)
    return x


@njit(cache=True)
def guarded_ukf_step(vehicle, tyre, Q_density, R, weights, x, P, P0, previous, current, dt, unit):
    """:func:`ukf_step` within the rules of :mod:`vestim.estimators.guard`: returns ``(x, flags)``.

    The covariance is checked before each Cholesky factorisation (and restarts from ``P0``
    if it is not positive definite), the state after the update.
    """
    flags = 0
    if not is_positive_definite(P):
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    x, cycle_flags = _ukf_cycle(vehicle, tyre, Q_density, R, weights, x, P, P0, previous, current, dt, unit, True)
    return x, flags | cycle_flags | guard_kalman(x, P, P0, current, vehicle)


@njit(cache=True)
def _ukf_cycle(vehicle, tyre, Q_density, R, weights, x, P, P0, previous, current, dt, unit, guarded):
    Wm, Wc, lam = weights
    flags = 0
    count = 2 * ESTIMATE_SIZE + 1
    sigmas = np.empty((count, ESTIMATE_SIZE))
    merwe_sigma_points(x, P, lam, sigmas)  # sigma points of (x, P)
    sigmas_f = np.empty((count, ESTIMATE_SIZE))
    for i in range(count):
        sigmas_f[i] = transition(vehicle, tyre, sigmas[i], previous, dt, unit) if dt > 0.0 else sigmas[i]  # f(sigma)
    x, predicted = unscented_transform(sigmas_f, Wm, Wc, Q_density * dt)  # x = sum Wm f, P = sum Wc ... + Q
    P[:, :] = predicted
    if guarded:
        flags |= guard_kalman(x, P, P0, current, vehicle)
        if not is_positive_definite(P):
            P[:, :] = P0
            flags |= FLAG_COVARIANCE_RESET
    merwe_sigma_points(x, P, lam, sigmas_f)  # sigma points of the predicted (x, P)
    sigmas_h = np.empty((count, FILTER_MEASUREMENT_SIZE))
    for i in range(count):
        sigmas_h[i] = measure(vehicle, tyre, sigmas_f[i], current, unit)  # h(f(sigma))
    return ukf_update(x, P, sigmas_f, sigmas_h, Wm, Wc, measured(vehicle, current), R), flags


@njit(cache=True)
def _ukf_batch(vehicle, tyre, Q_density, R, weights, times, measurements, x, P, out, flags):
    unit = unit_scratch()
    P0 = P.copy()
    last = -1  # the last sample used: its inputs drive the prediction to the next one
    for k in range(times.shape[0]):
        if not plausible(measurements[k]):
            flags[k] = FLAG_SKIPPED  # not used: the estimate and covariance are held
        else:
            dt = times[k] - times[last] if last >= 0 else 0.0
            x, flags[k] = guarded_ukf_step(
                vehicle, tyre, Q_density, R, weights, x, P, P0, measurements[max(last, 0)], measurements[k], dt, unit
            )
            last = k
        out[k] = x


def sigma_weights(tuning: KalmanTuning):
    """``(Wm, Wc, lambda)`` of the tuning's sigma points."""
    return merwe_weights(ESTIMATE_SIZE, tuning.alpha, tuning.beta, tuning.kappa)


def run_ukf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None) -> EstimateResult:
    """The UKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    times, measurements, x, out = batch_inputs(vehicle, times, measurements, initial)
    params = kernel_parameters(vehicle)
    flags = np.zeros(times.shape[0], dtype=np.uint8)
    _ukf_batch(params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance(), sigma_weights(tuning), times, measurements, x, tuning.initial_covariance(), out, flags)
    return EstimateResult(estimator=NAME, t=times, vx=out[:, E_VX], vy=out[:, E_VY], yaw_rate=out[:, E_YAW_RATE], status=status_labels(flags))


class UnscentedKalmanFilter(KalmanStreaming):
    """The UKF for streaming use: ``step(sample)`` returns the filtered estimate at ``sample.t``."""

    def __init__(self, vehicle: Vehicle, tuning: KalmanTuning = DEFAULT_TUNING, initial=None):
        super().__init__(vehicle, tuning, initial)
        self._weights = sigma_weights(tuning)

    def _cycle(self, previous, current, dt):
        p = self._params
        return guarded_ukf_step(
            p.vehicle, p.tyre, self._Q_density, self._R, self._weights, self._x, self._P, self._P0, previous, current, dt, self._unit
        )


register(Estimator(
    name=NAME,
    summary="an unscented Kalman filter on the same model (Van der Merwe's sigma points)",
    role="estimator",
    batch=run_ukf,
    defaults=DEFAULT_TUNING,
    streaming=UnscentedKalmanFilter,
))  # fmt: skip
