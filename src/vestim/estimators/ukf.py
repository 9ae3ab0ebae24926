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

from vestim.estimators.base import EstimateResult
from vestim.estimators.guard import (
    FLAG_COVARIANCE_RESET,
    is_positive_definite,
)
from vestim.estimators.kalman import (
    merwe_sigma_points,
    merwe_weights,
    ukf_update,
    unscented_transform,
)
from vestim.estimators.process import measure, measured, transition
from vestim.estimators.registry import Estimator, register
from vestim.estimators.streaming import KalmanStreaming, guard_kalman, kalman_batch, run_kalman
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters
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


def sigma_weights(tuning: KalmanTuning):
    """``(Wm, Wc, lambda)`` of the tuning's sigma points."""
    return merwe_weights(ESTIMATE_SIZE, tuning.alpha, tuning.beta, tuning.kappa)


def ukf_arguments(params, tuning: KalmanTuning) -> tuple:
    """The UKF cycle's arguments: the vehicle's kernel arrays, ``Q`` per second, ``R`` and the sigma-point weights."""
    return (params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance(), sigma_weights(tuning))


@njit(cache=True)
def ukf_cycle(arguments, x, P, P0, previous, current, dt, unit):
    """:func:`guarded_ukf_step` in the Kalman filters' cycle shape (:mod:`vestim.estimators.streaming`)."""
    vehicle, tyre, Q_density, R, weights = arguments
    return guarded_ukf_step(vehicle, tyre, Q_density, R, weights, x, P, P0, previous, current, dt, unit)


@njit(cache=True)
def _ukf_batch(arguments, times, measurements, x, P, out, flags):
    kalman_batch(ukf_cycle, arguments, times, measurements, x, P, out, flags)


def run_ukf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None) -> EstimateResult:
    """The UKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    return run_kalman(NAME, _ukf_batch, ukf_arguments(kernel_parameters(vehicle), tuning), vehicle, times, measurements, tuning, initial)


class UnscentedKalmanFilter(KalmanStreaming):
    """The UKF for streaming use: ``UnscentedKalmanFilter(vehicle, tuning, initial).step(sample)`` returns the filtered estimate at ``sample.t``."""

    cycle = staticmethod(ukf_cycle)
    arguments = staticmethod(ukf_arguments)


register(Estimator(
    name=NAME,
    summary="an unscented Kalman filter on the same model (Van der Merwe's sigma points)",
    role="estimator",
    batch=run_ukf,
    defaults=DEFAULT_TUNING,
    streaming=UnscentedKalmanFilter,
))  # fmt: skip
