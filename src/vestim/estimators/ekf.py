"""Extended Kalman filter on the one vehicle model (baseline for the SMO).

State, process and measurement models: :mod:`vestim.estimators.process`.  Each sample:
predict from the previous sample with its inputs held, then update with this sample's
``(ax, ay, yaw rate)`` in Joseph form (the covariance stays symmetric positive definite).
A sample with a NaN or inf is not used; the guard (:mod:`vestim.estimators.guard`) keeps the
state finite and bounded and the covariance positive definite.
"""

from __future__ import annotations

from numba import njit

from vestim.estimators.base import EstimateResult
from vestim.estimators.guard import (
    FLAG_COVARIANCE_RESET,
    is_positive_definite,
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
from vestim.estimators.streaming import KalmanStreaming, guard_kalman, kalman_batch, run_kalman
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.physics.model import kernel_parameters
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


def ekf_arguments(params, tuning: KalmanTuning) -> tuple:
    """The EKF cycle's arguments: the vehicle's kernel arrays, ``Q`` per second and ``R``."""
    return (params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance())


@njit(cache=True)
def ekf_cycle(arguments, x, P, P0, previous, current, dt, unit):
    """:func:`guarded_ekf_step` in the Kalman filters' cycle shape (:mod:`vestim.estimators.streaming`)."""
    vehicle, tyre, Q_density, R = arguments
    return guarded_ekf_step(vehicle, tyre, Q_density, R, x, P, P0, previous, current, dt, unit)


@njit(cache=True)
def _ekf_batch(arguments, times, measurements, x, P, out, flags):
    kalman_batch(ekf_cycle, arguments, times, measurements, x, P, out, flags)


def run_ekf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None) -> EstimateResult:
    """The EKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    return run_kalman(NAME, _ekf_batch, ekf_arguments(kernel_parameters(vehicle), tuning), vehicle, times, measurements, tuning, initial)


class ExtendedKalmanFilter(KalmanStreaming):
    """The EKF for streaming use: ``ExtendedKalmanFilter(vehicle, tuning, initial).step(sample)`` returns the filtered estimate at ``sample.t``."""

    cycle = staticmethod(ekf_cycle)
    arguments = staticmethod(ekf_arguments)


register(Estimator(
    name=NAME,
    summary="an extended Kalman filter on the same model (the Jacobians by central differences)",
    role="estimator",
    batch=run_ekf,
    defaults=DEFAULT_TUNING,
    streaming=ExtendedKalmanFilter,
))  # fmt: skip

__all__ = ["NAME", "ExtendedKalmanFilter", "ekf_step", "guarded_ekf_step", "run_ekf"]
