"""The one-sigma uncertainty of every estimate: the ``vx_std, vy_std, yaw_rate_std, beta_std`` columns.

Each variance is a sum of independent parts, then the calibrated scale of its state
(:class:`~vestim.physics.uncertainty.UncertaintyModel`, the vehicle file's ``[uncertainty]``)::

    vx_std^2       = own_vx^2 + floor_vx^2 + (e_R vx)^2 + (e_C s_x vx)^2
    vy_std^2       = own_vy^2 + floor_vy^2 + (e_C v_r)^2 + (e_l r)^2 + D
    yaw_rate_std^2 = own_r^2 + floor_r^2

- ``own``: the estimator's own standard deviation: the square root of the EKF's and UKF's
  covariance diagonal (the noise they are tuned with).  The SMO carries no covariance: its own
  part is 0 and the rest is its error model.
- **The vehicle file's parameters** (the error a wrong file leaves, which no filter's covariance
  knows).  A relative stiffness (or mass) error ``e_C`` changes the slip a measured force needs
  by ``e_C`` of itself: the rear axle's lateral velocity ``v_r = vy - l_r r`` (the rear slip
  angle times vx, from which the model reads vy: eq 17 with the rear wheels' x) and the
  longitudinal slip ``s_x = m |a_x| / sum_i B C D_i F_z,i`` (the linear tyre's slip for the
  measured force) times vx.  A CG error ``e_l`` moves vy by ``e_l r`` in a turn (vy = l_r r + v_r).
  A rolling-radius error ``e_R`` moves the wheel speeds' vx by ``e_R vx``.
- ``D``: the error the kinematics see.  ``vy_hat`` less the integral of ``a_y - vx r``,
  high-passed twice (:func:`kinematic_band`), is the part of vy's error that changes within
  about a second; ``D`` is :data:`DOUBT_SCALE` times its power, low-passed
  (:data:`DOUBT_TIME`).  It is what the safety net weighs vy with
  (:mod:`vestim.estimators.safety_net`), and what makes an interval widen on a car whose file is
  wrong in a way the parameter terms do not foresee.

The sideslip's standard deviation is the first-order propagation through ``atan2(vy, vx)``.
After the safety net (``vy = w vy_hat``) vy's variance is ``vy_std^2 + ((1 - w) vy_hat)^2``: the
net moves the estimate by ``(1 - w) vy_hat``, a bias counted in full, and its error is the
estimator's besides (:func:`after_safety_net`).
docs/uncertainty.md has the coverage this gives on cars it was not chosen on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.checks import is_number
from vestim.errors import InputError
from vestim.layout import E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, M_AX, M_AY, M_YAW_RATE, MEASUREMENT_SIZE, STD_COLUMNS, STD_SIZE, STD_VX, STD_VY, STD_YAW_RATE, STD_BETA, WHEEL_COUNT
from vestim.physics.model import LOAD_STATIC, LONG_B, LONG_C, LONG_D, MASS, WHEEL_X, kernel_parameters
from vestim.physics.params import Vehicle
from vestim.physics.uncertainty import DEFAULT_UNCERTAINTY, UncertaintyModel

# --- layout of the model array (UncertaintyModel.kernel_array: its fields in order) ---
(U_STIFFNESS, U_CG, U_WHEEL_RADIUS, U_VX_FLOOR, U_VY_FLOOR, U_YAW_RATE_FLOOR, U_SCALE_VX, U_SCALE_VY, U_SCALE_YAW_RATE, MODEL_SIZE) = range(10)  # fmt: skip

#: Time constant [s] of each of the two high-passes that leave the band of vy's error the kinematics see.
KINEMATIC_TIME = 0.5
#: The doubt of vy over the power of its error in that band [-]: the error beneath the band counted too.
DOUBT_SCALE = 2.0
#: Time constant [s] of the low-passed doubt.
DOUBT_TIME = 1.2
#: The rear-left wheel: its x is ``-l_r``.
REAR_WHEEL = 2
#: The largest sideslip standard deviation [rad]: where the car is about still the sideslip says nothing.
BETA_STD_LIMIT = math.pi

# the state carried between the parts of a log (one flat array)
(B_PREVIOUS_TIME,  # s, the last usable sample (NaN before one)
 B_PREVIOUS_VY,  # m/s, vy_hat at that sample
 B_ONCE,  # m/s, vy_hat less the kinematic integral, high-passed once
 B_BAND,  # m/s, the same high-passed twice
 B_DOUBT,  # m^2/s^2, DOUBT_SCALE times the band's square, low-passed
 BAND_STATE_SIZE) = range(6)  # fmt: skip


def band_state() -> np.ndarray:
    """The state of :func:`kinematic_band` before a log's first sample."""
    state = np.zeros(BAND_STATE_SIZE)
    state[B_PREVIOUS_TIME] = math.nan
    return state


@njit(cache=True, error_model="numpy", inline="always")
def kinematic_band(state, t, vy, ay, vx, yaw_rate):
    """Advance the band of vy's error the kinematics see by one sample (module docstring); returns ``(band, dt)``.

    ``state`` (:func:`band_state`) in place; ``vy`` is the estimator's, ``ay`` [m/s^2] and ``yaw_rate``
    [rad/s] the measured ones, ``vx`` the estimate's.  The first sample starts the filters
    (``dt`` = 0).  Also the safety net's (:mod:`vestim.estimators.safety_net`).
    """
    if math.isfinite(state[B_PREVIOUS_TIME]):
        dt = t - state[B_PREVIOUS_TIME]
    else:
        dt = 0.0
        state[B_PREVIOUS_VY] = vy
    state[B_PREVIOUS_TIME] = t
    keep = KINEMATIC_TIME / (KINEMATIC_TIME + dt)
    step = vy - state[B_PREVIOUS_VY] - dt * (ay - vx * yaw_rate)
    once = keep * (state[B_ONCE] + step)
    state[B_BAND] = keep * (state[B_BAND] + once - state[B_ONCE])
    state[B_ONCE], state[B_PREVIOUS_VY] = once, vy
    state[B_DOUBT] += dt / (DOUBT_TIME + dt) * (DOUBT_SCALE * state[B_BAND] * state[B_BAND] - state[B_DOUBT])
    return state[B_BAND], dt


@njit(cache=True, error_model="numpy", inline="always")
def sideslip_std(vx, vy, vx_std, vy_std):
    """First-order standard deviation [rad] of ``atan2(vy, vx)`` (at most :data:`BETA_STD_LIMIT`)."""
    speed_squared = vx * vx + vy * vy
    if not speed_squared > 0.0:
        return BETA_STD_LIMIT
    return min(math.sqrt((vx * vy_std) ** 2 + (vy * vx_std) ** 2) / speed_squared, BETA_STD_LIMIT)


@njit(cache=True, error_model="numpy", inline="always")
def _longitudinal_stiffness(vehicle, tyre):
    """``sum_i B C D_i F_z,i`` [N per unit slip] at the static loads."""
    total = 0.0
    for wheel in range(WHEEL_COUNT):
        total += tyre[LONG_B + wheel] * tyre[LONG_C + wheel] * tyre[LONG_D + wheel] * vehicle[LOAD_STATIC + wheel]
    return total


@njit(cache=True, error_model="numpy")
def uncertainty_into(vehicle, tyre, model, times, rows, estimates, own, state, out):
    """The standard deviations (module docstring) of each sample's estimate into ``out`` (n, STD_SIZE).

    ``estimates`` (n, 3) is the estimator's (before the safety net), ``own`` (n, 3) its own
    standard deviations (NaN: none, counted as 0), ``state`` (:func:`band_state`) carried over.
    A sample whose estimate is not finite gets NaN; one whose ay or yaw rate is not finite leaves
    the band as it was.
    """
    stiffness_x = _longitudinal_stiffness(vehicle, tyre)
    rear_x = vehicle[WHEEL_X + REAR_WHEEL]
    for k in range(times.shape[0]):
        vx, vy, yaw_rate = estimates[k, E_VX], estimates[k, E_VY], estimates[k, E_YAW_RATE]
        row = rows[k]
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(yaw_rate)):
            for column in range(STD_SIZE):
                out[k, column] = math.nan
            continue
        if math.isfinite(row[M_AY]) and math.isfinite(row[M_YAW_RATE]):
            kinematic_band(state, times[k], vy, row[M_AY], vx, row[M_YAW_RATE])
        own_vx = own[k, E_VX] if math.isfinite(own[k, E_VX]) else 0.0
        own_vy = own[k, E_VY] if math.isfinite(own[k, E_VY]) else 0.0
        own_r = own[k, E_YAW_RATE] if math.isfinite(own[k, E_YAW_RATE]) else 0.0
        slip_x = vehicle[MASS] * abs(row[M_AX]) / stiffness_x if math.isfinite(row[M_AX]) else 0.0
        rear_lateral = vy + rear_x * yaw_rate  # v_r = vy - l_r r
        variance_vx = own_vx**2 + model[U_VX_FLOOR] ** 2 + (model[U_WHEEL_RADIUS] * vx) ** 2 + (model[U_STIFFNESS] * slip_x * vx) ** 2
        variance_vy = own_vy**2 + model[U_VY_FLOOR] ** 2 + (model[U_STIFFNESS] * rear_lateral) ** 2 + (model[U_CG] * yaw_rate) ** 2 + state[B_DOUBT]
        variance_r = own_r**2 + model[U_YAW_RATE_FLOOR] ** 2
        vx_std = model[U_SCALE_VX] * math.sqrt(variance_vx)
        vy_std = model[U_SCALE_VY] * math.sqrt(variance_vy)
        out[k, STD_VX] = vx_std
        out[k, STD_VY] = vy_std
        out[k, STD_YAW_RATE] = model[U_SCALE_YAW_RATE] * math.sqrt(variance_r)
        out[k, STD_BETA] = sideslip_std(vx, vy, vx_std, vy_std)


@njit(cache=True, error_model="numpy")
def after_safety_net(estimator_vy, weights, estimates, out):
    """``out`` (n, STD_SIZE) of the estimator's estimate made that of the safety net's (module docstring), in place.

    ``estimator_vy`` (n,) is the estimator's vy, ``weights`` (n,) the net's weight of it,
    ``estimates`` (n, 3) the net's output.
    """
    for k in range(estimator_vy.shape[0]):
        weight = weights[k]
        vy_std = math.sqrt(out[k, STD_VY] ** 2 + ((1.0 - weight) * estimator_vy[k]) ** 2)
        out[k, STD_VY] = vy_std
        out[k, STD_BETA] = sideslip_std(estimates[k, E_VX], estimates[k, E_VY], out[k, STD_VX], vy_std)


#: The status of a sample whose ``beta_std`` exceeds the threshold the user sets (``--max-beta-std``).
LOW_CONFIDENCE = "low-confidence"


def check_max_beta_std(threshold) -> None:
    """An :class:`~vestim.errors.InputError` unless ``threshold`` is None or a finite number > 0 [rad]."""
    if threshold is not None and not (is_number(threshold) and threshold > 0.0):
        raise InputError(f"max_beta_std must be a finite number > 0 [rad], got {threshold!r}")


def confidence_status(status, std, threshold):
    """``status`` (per sample) with :data:`LOW_CONFIDENCE` where ``std``'s ``beta_std`` exceeds ``threshold`` [rad] (joined by ``+`` to a status that is not ``ok``).

    ``threshold`` None, or ``std`` None, leave ``status`` as it is.
    """
    if threshold is None or std is None:
        return status
    import pandas as pd

    low = ~(std[:, STD_BETA] <= threshold)  # NaN: no interval, low confidence
    if not low.any():
        return status
    labels = np.asarray(status, dtype=object).copy()
    labels[low] = [LOW_CONFIDENCE if label == "ok" else f"{label}+{LOW_CONFIDENCE}" for label in labels[low]]
    return pd.Categorical(labels)


class UncertaintyTracker:
    """The standard deviations over consecutive parts of one log (:meth:`apply`) or one sample at a time (:meth:`step`), the band's state carried over."""

    def __init__(self, vehicle: Vehicle, model: UncertaintyModel | None = None):
        params = kernel_parameters(vehicle)
        self._vehicle, self._tyre = params.vehicle, params.tyre
        self.model = DEFAULT_UNCERTAINTY if model is None else model
        self._model = self.model.kernel_array()
        self._state = band_state()
        self._one = {"time": np.empty(1), "row": np.empty((1, MEASUREMENT_SIZE)), "estimate": np.empty((1, ESTIMATE_SIZE)), "own": np.empty((1, ESTIMATE_SIZE)),
                     "std": np.empty((1, STD_SIZE))}  # fmt: skip

    def apply(self, times: np.ndarray, rows: np.ndarray, arrays) -> None:
        """:func:`uncertainty_into` on the next part: ``arrays.std`` of ``arrays.estimate`` and ``arrays.own_std`` (an :class:`~vestim.estimators.base.EstimateArrays`)."""
        uncertainty_into(self._vehicle, self._tyre, self._model, np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(rows, dtype=float),
                         arrays.estimate, arrays.own_std, self._state, arrays.std)  # fmt: skip


    def step(self, t: float, row: np.ndarray, estimate: np.ndarray, own=None) -> dict:
        """The standard deviations of one sample's ``estimate`` (3,) with the estimator's ``own`` (3,; None: none): ``{"vx_std": ..., "beta_std": ...}``."""
        one = self._one
        one["time"][0] = t
        one["row"][0] = row
        one["estimate"][0] = estimate
        one["own"][0] = np.nan if own is None else own
        uncertainty_into(self._vehicle, self._tyre, self._model, one["time"], one["row"], one["estimate"], one["own"], self._state, one["std"])
        return {column: float(value) for column, value in zip(STD_COLUMNS, one["std"][0])}


__all__ = ["BETA_STD_LIMIT", "LOW_CONFIDENCE", "check_max_beta_std", "confidence_status", "UncertaintyTracker", "after_safety_net", "band_state", "kinematic_band", "sideslip_std", "uncertainty_into"]
