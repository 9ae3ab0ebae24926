"""Extended Kalman filter on the one vehicle model (baseline for the SMO).

State, process and measurement models: :mod:`vestim.estimators.process`.  Each sample:
predict from the previous sample with its inputs held, then update with this sample's
``(ax, ay, yaw rate)`` in Joseph form (the covariance stays symmetric positive definite).
A sample with a NaN or inf is not used; the guard (:mod:`vestim.estimators.guard`) keeps the
state finite and bounded and the covariance positive definite.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateResult
from vestim.estimators.guard import FLAG_COVARIANCE_RESET
from vestim.estimators.process import (
    measure_into,
    measured_into,
    measurement_jacobian_into,
    transition_into,
    transition_jacobian_into,
)
from vestim.estimators.search import KALMAN_SEARCH
from vestim.estimators.registry import Estimator, register
from vestim.estimators.streaming import KalmanRunner, adaptive_cycle, KalmanStreaming, guard_kalman, kalman_batch, kalman_export_plan, run_kalman
from vestim.estimators.kalman import covariance_predict, joseph_update, joseph_workspace
from vestim.estimators.small_linalg import cholesky_lower
from vestim.physics.kalman_tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters
from vestim.physics.adaptation import FrictionAdaptation
from vestim.physics.params import Vehicle

#: The name the EKF is registered under.
NAME = "ekf"
#: The EKF's scratch (:func:`ekf_workspace`): its Jacobians, F P, h(x), z and the update's.
EkfWork = namedtuple("EkfWork", "F H FP hx z update")


@njit(cache=True, inline="always")
def ekf_predict_step(vehicle, tyre, Q_density, x, P, previous, dt, unit, work):
    """EKF prediction over ``dt`` with the inputs of ``previous`` held: x, P in place."""
    if dt > 0.0:
        transition_jacobian_into(vehicle, tyre, x, previous, dt, unit, work.F)  # F = df/dx at the prior x
        transition_into(vehicle, tyre, x, previous, dt, unit, x)  # x = f(x)
        covariance_predict(work.F, P, Q_density, dt, work.FP)  # P = F P F' + Q


@njit(cache=True, inline="always")
def ekf_update_step(vehicle, tyre, R, x, P, current, unit, work):
    """EKF update with the measurement of ``current`` in Joseph form: x, P in place."""
    measurement_jacobian_into(vehicle, tyre, x, current, unit, work.H)  # H = dh/dx
    measure_into(vehicle, tyre, x, current, unit, work.hx)  # h(x)
    measured_into(vehicle, current, work.z)
    joseph_update(x, P, work.z, work.hx, work.H, R, work.update)


@njit(cache=True)
def ekf_step(vehicle, tyre, Q_density, R, x, P, previous, current, dt, unit):
    """One EKF cycle from the previous sample (inputs ``previous``) to ``current``: x, P in place; returns x."""
    work = ekf_workspace()
    ekf_predict_step(vehicle, tyre, Q_density, x, P, previous, dt, unit, work)
    ekf_update_step(vehicle, tyre, R, x, P, current, unit, work)
    return x


@njit(cache=True, inline="always")
def guarded_ekf_step(vehicle, tyre, Q_density, R, work, x, P, P0, previous, current, dt, unit):
    """:func:`ekf_step` within the rules of :mod:`vestim.estimators.guard`: x, P in place; returns ``(x, flags)``.

    The state and covariance are checked after the prediction and after the update.
    """
    flags = 0
    factor = work.FP  # free between the steps
    if not cholesky_lower(P, factor, 1.0):  # not positive definite
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    ekf_predict_step(vehicle, tyre, Q_density, x, P, previous, dt, unit, work)
    flags |= guard_kalman(x, P, P0, current, vehicle)
    if not cholesky_lower(P, factor, 1.0):
        P[:, :] = P0
        flags |= FLAG_COVARIANCE_RESET
    ekf_update_step(vehicle, tyre, R, x, P, current, unit, work)
    return x, flags | guard_kalman(x, P, P0, current, vehicle)


@njit(cache=True)
def ekf_workspace():
    """A fresh set of the EKF's scratch arrays, one per filter: F, H, F P, h(x), z and the update's (:func:`~vestim.estimators.kalman.joseph_workspace`)."""
    return EkfWork(
        np.zeros((ESTIMATE_SIZE, ESTIMATE_SIZE)), np.zeros((FILTER_MEASUREMENT_SIZE, ESTIMATE_SIZE)), np.zeros((ESTIMATE_SIZE, ESTIMATE_SIZE)),
        np.zeros(FILTER_MEASUREMENT_SIZE), np.zeros(FILTER_MEASUREMENT_SIZE), joseph_workspace(ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE),
    )  # fmt: skip


def ekf_arguments(params, tuning: KalmanTuning) -> tuple:
    """The EKF cycle's arguments: the vehicle's kernel arrays, ``Q`` per second, ``R`` and a workspace of its own."""
    return (params.vehicle, params.tyre, tuning.process_density(), tuning.measurement_covariance(), ekf_workspace())


@njit(cache=True)
def ekf_cycle(arguments, x, P, P0, previous, current, dt, unit):
    """:func:`guarded_ekf_step` in the Kalman filters' cycle shape (:mod:`vestim.estimators.streaming`)."""
    vehicle, tyre, Q_density, R, work = arguments
    return guarded_ekf_step(vehicle, tyre, Q_density, R, work, x, P, P0, previous, current, dt, unit)


@njit(cache=True)
def adaptive_ekf_cycle(arguments, settings, friction, x, P, P0, previous, current, dt, unit, told_previous, told_current):
    """:func:`ekf_cycle` with the friction adapted (:func:`~vestim.estimators.streaming.adaptive_cycle`)."""
    return adaptive_cycle(ekf_cycle, arguments, settings, friction, x, P, P0, previous, current, dt, unit, told_previous, told_current)


@njit(cache=True)
def _ekf_batch(arguments, settings, friction, adapt, times, measurements, x, P, P0, carry, carry_time, out, own_std, flags, mu_out, friction_out):
    kalman_batch(ekf_cycle, arguments, settings, friction, adapt, times, measurements, x, P, P0, carry, carry_time, out, own_std, flags, mu_out, friction_out)


def ekf_runner(vehicle: Vehicle, tuning: KalmanTuning, initial=None, friction: FrictionAdaptation | None = None) -> KalmanRunner:
    """The EKF over a log in parts (:class:`~vestim.estimators.streaming.KalmanRunner`)."""
    return KalmanRunner(_ekf_batch, ekf_arguments(kernel_parameters(vehicle), tuning), vehicle, tuning, initial, friction)


#: The C names of the cycle's arguments but the workspace (:func:`~vestim.estimators.streaming.kalman_export_plan`).
EXPORT_NAMES = (("vehicle", None), ("tyre", None), ("Q_density", None), ("R", None))


def export_plan(vehicle: Vehicle, tuning: KalmanTuning):
    """What the exported C of the EKF is made of: :func:`ekf_cycle` and its arguments."""
    return kalman_export_plan(ekf_cycle, ekf_arguments, EXPORT_NAMES, vehicle, tuning)


def run_ekf(vehicle: Vehicle, times, measurements, tuning: KalmanTuning = DEFAULT_TUNING, initial=None, friction: FrictionAdaptation | None = None,
            uncertainty=None) -> EstimateResult:  # fmt: skip
    """The EKF over a whole log (arrays as for :func:`vestim.estimators.smo.run_smo`)."""
    return run_kalman(NAME, _ekf_batch, ekf_arguments(kernel_parameters(vehicle), tuning), vehicle, times, measurements, tuning, initial, friction, uncertainty)


class ExtendedKalmanFilter(KalmanStreaming):
    """The EKF for streaming use: ``ExtendedKalmanFilter(vehicle, tuning, initial).step(sample)`` returns the filtered estimate at ``sample.t``."""

    cycle = staticmethod(ekf_cycle)
    adaptive_cycle = staticmethod(adaptive_ekf_cycle)
    arguments = staticmethod(ekf_arguments)


register(Estimator(
    name=NAME,
    summary="an extended Kalman filter on the same model (the Jacobians by central differences)",
    role="estimator",
    batch=run_ekf,
    defaults=DEFAULT_TUNING,
    export=export_plan,
    runner=ekf_runner,
    adapts_friction=True,
    has_uncertainty=True,
    streaming=ExtendedKalmanFilter,
    search=KALMAN_SEARCH,
))  # fmt: skip

__all__ = ["NAME", "ExtendedKalmanFilter", "ekf_step", "guarded_ekf_step", "run_ekf"]
