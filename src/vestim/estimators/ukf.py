"""Unscented Kalman filter on the one vehicle model (baseline for the SMO).

Van der Merwe's scaled sigma points; after the prediction the sigma points are drawn again
from the predicted mean and covariance (process noise included) for the measurement update.
That is what filterpy's ``UnscentedKalmanFilter`` does, and ours equals it to rounding on the
same model and tuning (``tests/test_ukf.py``); on a linear model it is exactly the Kalman
filter, as the EKF is (``tests/test_kalman.py``).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateResult
from vestim.estimators.guard import FLAG_COVARIANCE_RESET
from vestim.estimators.kalman import merwe_sigma_points, merwe_weights, ukf_update, ukf_update_workspace, unscented_transform
from vestim.estimators.process import measure_at, measured_into, transition_at
from vestim.estimators.search import KALMAN_SEARCH
from vestim.estimators.registry import Estimator, register
from vestim.estimators.streaming import KalmanRunner, adaptive_cycle, KalmanStreaming, guard_kalman, kalman_batch, kalman_export_plan, run_kalman
from vestim.estimators.small_linalg import cholesky_lower
from vestim.physics.kalman_tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters
from vestim.physics.adaptation import FrictionAdaptation
from vestim.physics.params import Vehicle

#: The name the UKF is registered under.
NAME = "ukf"
#: The UKF's scratch (:func:`ukf_workspace`): the sigma points, their predictions and measurements, a Cholesky factor, z and the update's.
UkfWork = namedtuple("UkfWork", "sigmas sigmas_f sigmas_h factor z update")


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
    if not cholesky_lower(P, work.factor, 1.0):  # not positive definite
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    flags |= _ukf_cycle(vehicle, tyre, Q_density, R, weights, work, x, P, P0, previous, current, dt, unit, True)
    return x, flags | guard_kalman(x, P, P0, current, vehicle)


@njit(cache=True, inline="always")
def _ukf_cycle(vehicle, tyre, Q_density, R, weights, work, x, P, P0, previous, current, dt, unit, guarded):
    Wm, Wc, lam = weights
    sigmas, sigmas_f, sigmas_h, factor = work.sigmas, work.sigmas_f, work.sigmas_h, work.factor
    flags = 0
    merwe_sigma_points(x, P, lam, factor, sigmas)  # sigma points of (x, P)
    for i in range(sigmas.shape[0]):
        if dt > 0.0:
            sigmas_f[i, 0], sigmas_f[i, 1], sigmas_f[i, 2] = transition_at(vehicle, tyre, sigmas[i, 0], sigmas[i, 1], sigmas[i, 2], previous, dt, unit)  # f(sigma)
        else:
            sigmas_f[i, :] = sigmas[i, :]
    unscented_transform(sigmas_f, Wm, Wc, Q_density, dt, x, P)  # x = sum Wm f, P = sum Wc ... + Q
    if guarded:
        flags |= guard_kalman(x, P, P0, current, vehicle)
        if not cholesky_lower(P, factor, 1.0):
            P[:, :] = P0
            flags |= FLAG_COVARIANCE_RESET
    merwe_sigma_points(x, P, lam, factor, sigmas_f)  # sigma points of the predicted (x, P)
    for i in range(sigmas_f.shape[0]):
        sigmas_h[i, 0], sigmas_h[i, 1], sigmas_h[i, 2], sigmas_h[i, 3] = measure_at(vehicle, tyre, sigmas_f[i, 0], sigmas_f[i, 1], sigmas_f[i, 2], current, unit)  # h(f(sigma))
    measured_into(vehicle, current, work.z)
    ukf_update(x, P, sigmas_f, sigmas_h, Wm, Wc, work.z, R, work.update)
    return flags


@njit(cache=True)
def ukf_workspace():
    """A fresh set of the UKF's scratch arrays, one per filter: the sigma points, their predictions and measurements, a Cholesky factor, z and the update's (:func:`~vestim.estimators.kalman.ukf_update_workspace`)."""
    points = 2 * ESTIMATE_SIZE + 1
    return UkfWork(
        np.zeros((points, ESTIMATE_SIZE)), np.zeros((points, ESTIMATE_SIZE)), np.zeros((points, FILTER_MEASUREMENT_SIZE)),
        np.zeros((ESTIMATE_SIZE, ESTIMATE_SIZE)), np.zeros(FILTER_MEASUREMENT_SIZE), ukf_update_workspace(ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE),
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
def adaptive_ukf_cycle(arguments, settings, friction, x, P, P0, previous, current, dt, unit, told_previous, told_current):
    """:func:`ukf_cycle` with the friction adapted (:func:`~vestim.estimators.streaming.adaptive_cycle`)."""
    return adaptive_cycle(ukf_cycle, arguments, settings, friction, x, P, P0, previous, current, dt, unit, told_previous, told_current)


@njit(cache=True)
def _ukf_batch(arguments, settings, friction, adapt, times, measurements, x, P, P0, carry, carry_time, out, own_std, flags, mu_out, friction_out):
    kalman_batch(ukf_cycle, arguments, settings, friction, adapt, times, measurements, x, P, P0, carry, carry_time, out, own_std, flags, mu_out, friction_out)


def ukf_runner(vehicle: Vehicle, tuning: KalmanTuning, initial=None, friction: FrictionAdaptation | None = None) -> KalmanRunner:
    """The UKF over a log in parts (:class:`~vestim.estimators.streaming.KalmanRunner`)."""
    return KalmanRunner(_ukf_batch, ukf_arguments(kernel_parameters(vehicle), tuning), vehicle, tuning, initial, friction)


#: The C names of the cycle's arguments but the workspace (:func:`~vestim.estimators.streaming.kalman_export_plan`).
EXPORT_NAMES = (("vehicle", None), ("tyre", None), ("Q_density", None), ("R", None), ("weights", ("Wm", "Wc", "lam")))


def export_plan(vehicle: Vehicle, tuning: KalmanTuning):
    """What the exported C of the UKF is made of: :func:`ukf_cycle` and its arguments."""
    return kalman_export_plan(ukf_cycle, ukf_arguments, EXPORT_NAMES, vehicle, tuning)


def run_ukf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None, friction: FrictionAdaptation | None = None,
            uncertainty=None) -> EstimateResult:  # fmt: skip
    """The UKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    return run_kalman(NAME, _ukf_batch, ukf_arguments(kernel_parameters(vehicle), tuning), vehicle, times, measurements, tuning, initial, friction, uncertainty)


class UnscentedKalmanFilter(KalmanStreaming):
    """The UKF for streaming use: ``UnscentedKalmanFilter(vehicle, tuning, initial).step(sample)`` returns the filtered estimate at ``sample.t``."""

    cycle = staticmethod(ukf_cycle)
    adaptive_cycle = staticmethod(adaptive_ukf_cycle)
    arguments = staticmethod(ukf_arguments)


register(Estimator(
    name=NAME,
    summary="an unscented Kalman filter on the same model (Van der Merwe's sigma points)",
    role="estimator",
    batch=run_ukf,
    defaults=DEFAULT_TUNING,
    export=export_plan,
    runner=ukf_runner,
    adapts_friction=True,
    has_uncertainty=True,
    streaming=UnscentedKalmanFilter,
    search=KALMAN_SEARCH,
))  # fmt: skip
