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
from vestim.estimators.guard import FLAG_COVARIANCE_RESET
from vestim.estimators.kalman import merwe_weights
from vestim.estimators.process import measure_at, measured_into, transition_at
from vestim.estimators.registry import Estimator, register
from vestim.estimators.streaming import KalmanStreaming, guard_kalman, kalman_batch, run_kalman
from vestim.estimators.small_linalg import add_in_place, cholesky_lower, multiply, multiply_transposed, spd_inverse
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters
from vestim.physics.params import Vehicle

#: The name the UKF is registered under.
NAME = "ukf"


@njit(cache=True)
def ukf_step(vehicle, tyre, Q_density, R, weights, x, P, previous, current, dt, unit):
    """One UKF cycle from the previous sample (inputs ``previous``) to ``current``: x, P in place; returns x."""
    _ukf_cycle(vehicle, tyre, Q_density, R, weights, ukf_workspace(), x, P, P, previous, current, dt, unit, False)
    return x


@njit(cache=True, inline="always")
def guarded_ukf_step(vehicle, tyre, Q_density, R, weights, work, x, P, P0, previous, current, dt, unit):
    """:func:`ukf_step` within the rules of :mod:`vestim.estimators.guard`: x, P in place; returns ``(x, flags)``.

    The covariance is checked before each Cholesky factorisation (and restarts from ``P0``
    if it is not positive definite), the state after the update.
    """
    flags = 0
    if not cholesky_lower(P, work[3], 1.0):  # not positive definite
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    flags |= _ukf_cycle(vehicle, tyre, Q_density, R, weights, work, x, P, P0, previous, current, dt, unit, True)
    return x, flags | guard_kalman(x, P, P0, current, vehicle)


@njit(cache=True, inline="always")
def _sigma_points(x, P, lam, factor, sigmas):
    """Van der Merwe's sigma points of (x, P) into ``sigmas``: x, x + U_i, x - U_i, U the upper Cholesky factor of (n + lambda) P."""
    n = x.shape[0]
    cholesky_lower(P.T, factor, n + lam)  # from P's upper triangle; its columns are U's rows
    for j in range(n):
        sigmas[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            sigmas[i + 1, j] = x[j] + factor[j, i]
            sigmas[n + i + 1, j] = x[j] - factor[j, i]


@njit(cache=True, inline="always")
def _unscented_transform(points, Wm, Wc, noise, noise_scale, mean, covariance):
    """Weighted mean and covariance of ``points`` (rows), plus ``noise_scale`` noise, into ``mean`` and ``covariance``."""
    count, size = points.shape
    for j in range(size):
        total = 0.0
        for i in range(count):
            total += Wm[i] * points[i, j]
        mean[j] = total
    for a in range(size):
        for b in range(size):
            total = 0.0
            for i in range(count):
                total += (points[i, a] - mean[a]) * (Wc[i] * (points[i, b] - mean[b]))
            covariance[a, b] = total + noise[a, b] * noise_scale


@njit(cache=True, inline="always")
def _ukf_update(x, P, sigmas_f, sigmas_h, Wm, Wc, R, work):
    """The measurement update from the predicted sigma points and their measurements: x, P in place (``P - K S K^T``)."""
    _, _, _, _, factor4, zp, S, S_inverse, Pxz, K, SKt, KSKt, z = work
    _unscented_transform(sigmas_h, Wm, Wc, R, 1.0, zp, S)  # predicted measurement and its covariance
    for a in range(ESTIMATE_SIZE):
        for b in range(FILTER_MEASUREMENT_SIZE):
            total = 0.0
            for i in range(sigmas_f.shape[0]):
                total += Wc[i] * ((sigmas_f[i, a] - x[a]) * (sigmas_h[i, b] - zp[b]))  # cross covariance
            Pxz[a, b] = total
    spd_inverse(S, factor4, S_inverse)
    multiply(Pxz, S_inverse, K)  # gain
    for i in range(ESTIMATE_SIZE):
        correction = 0.0
        for j in range(FILTER_MEASUREMENT_SIZE):
            correction += K[i, j] * (z[j] - zp[j])
        x[i] = x[i] + correction
    multiply_transposed(S, K, SKt)
    multiply(K, SKt, KSKt)
    add_in_place(P, KSKt, -1.0)  # P - K S K'


@njit(cache=True, inline="always")
def _ukf_cycle(vehicle, tyre, Q_density, R, weights, work, x, P, P0, previous, current, dt, unit, guarded):
    Wm, Wc, lam = weights
    sigmas, sigmas_f, sigmas_h, factor = work[0], work[1], work[2], work[3]
    flags = 0
    _sigma_points(x, P, lam, factor, sigmas)  # sigma points of (x, P)
    for i in range(sigmas.shape[0]):
        if dt > 0.0:
            sigmas_f[i, 0], sigmas_f[i, 1], sigmas_f[i, 2] = transition_at(vehicle, tyre, sigmas[i, 0], sigmas[i, 1], sigmas[i, 2], previous, dt, unit)  # f(sigma)
        else:
            sigmas_f[i, :] = sigmas[i, :]
    _unscented_transform(sigmas_f, Wm, Wc, Q_density, dt, x, P)  # x = sum Wm f, P = sum Wc ... + Q
    if guarded:
        flags |= guard_kalman(x, P, P0, current, vehicle)
        if not cholesky_lower(P, factor, 1.0):
            P[:, :] = P0
            flags |= FLAG_COVARIANCE_RESET
    _sigma_points(x, P, lam, factor, sigmas_f)  # sigma points of the predicted (x, P)
    for i in range(sigmas_f.shape[0]):
        sigmas_h[i, 0], sigmas_h[i, 1], sigmas_h[i, 2], sigmas_h[i, 3] = measure_at(vehicle, tyre, sigmas_f[i, 0], sigmas_f[i, 1], sigmas_f[i, 2], current, unit)  # h(f(sigma))
    measured_into(vehicle, current, work[12])
    _ukf_update(x, P, sigmas_f, sigmas_h, Wm, Wc, R, work)
    return flags


@njit(cache=True)
def ukf_workspace():
    """A fresh set of the UKF's scratch arrays, one per filter: the sigma points, their predictions and measurements, Cholesky factors, z_pred, S, S^-1, Pxz, K, S K', K S K', z."""
    points = 2 * ESTIMATE_SIZE + 1
    return (
        np.zeros((points, ESTIMATE_SIZE)), np.zeros((points, ESTIMATE_SIZE)), np.zeros((points, FILTER_MEASUREMENT_SIZE)),
        np.zeros((ESTIMATE_SIZE, ESTIMATE_SIZE)), np.zeros((FILTER_MEASUREMENT_SIZE, FILTER_MEASUREMENT_SIZE)), np.zeros(FILTER_MEASUREMENT_SIZE),
        np.zeros((FILTER_MEASUREMENT_SIZE, FILTER_MEASUREMENT_SIZE)), np.zeros((FILTER_MEASUREMENT_SIZE, FILTER_MEASUREMENT_SIZE)),
        np.zeros((ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE)), np.zeros((ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE)),
        np.zeros((FILTER_MEASUREMENT_SIZE, ESTIMATE_SIZE)), np.zeros((ESTIMATE_SIZE, ESTIMATE_SIZE)), np.zeros(FILTER_MEASUREMENT_SIZE),
    )  # fmt: skip


def sigma_weights(tuning: KalmanTuning):
    """``(Wm, Wc, lambda)`` of the tuning's sigma points."""
    return merwe_weights(ESTIMATE_SIZE, tuning.alpha, tuning.beta, tuning.kappa)


def ukf_arguments(params, tuning: KalmanTuning) -> tuple:
    """The UKF cycle's arguments: the vehicle's kernel arrays, ``Q`` per second, ``R``, the sigma-point weights and a workspace of its own."""
    return (params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance(), sigma_weights(tuning), ukf_workspace())


@njit(cache=True)
def ukf_cycle(arguments, x, P, P0, previous, current, dt, unit):
    """:func:`guarded_ukf_step` in the Kalman filters' cycle shape (:mod:`vestim.estimators.streaming`)."""
    vehicle, tyre, Q_density, R, weights, work = arguments
    return guarded_ukf_step(vehicle, tyre, Q_density, R, weights, work, x, P, P0, previous, current, dt, unit)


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
