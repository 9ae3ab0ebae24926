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
from vestim.layout import E_VX, E_VY, E_YAW_RATE, M_AX, M_AY, M_YAW_RATE, STD_COLUMNS, STD_SIZE, STD_VX, STD_VY, STD_YAW_RATE, STD_BETA, WHEEL_COUNT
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

# the state of the kinematic band, carried between samples and the parts of a log (one flat array; zeros before the first sample)
(B_STARTED,  # 1 once the band has had a sample, else 0
 B_ELAPSED,  # s, the time since the band's last sample
 B_PREVIOUS_VY,  # m/s, vy_hat at that sample
 B_ONCE,  # m/s, vy_hat less the kinematic integral, high-passed once
 B_BAND,  # m/s, the same high-passed twice
 B_DOUBT,  # m^2/s^2, DOUBT_SCALE times the band's square, low-passed
 BAND_STATE_SIZE) = range(7)  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def low_pass(value, target, dt, time_constant):
    """One step [dt s] of a first-order low-pass of time constant ``time_constant`` [s] from ``value`` towards ``target`` (the band's and the safety net's)."""
    return value + dt / (time_constant + dt) * (target - value)


def band_state() -> np.ndarray:
    """The state of :func:`kinematic_band` before a log's first sample (zeros: what the exported C starts from too)."""
    return np.zeros(BAND_STATE_SIZE)


@njit(cache=True, error_model="numpy", inline="always")
def kinematic_band(state, dt, vy, ay, vx, yaw_rate):
    """Advance the band of vy's error the kinematics see by a sample ``dt`` [s] after the previous one (module docstring).

    ``state`` (:func:`band_state`) in place; ``vy`` is the estimator's, ``ay`` [m/s^2] and ``yaw_rate``
    [rad/s] the measured ones, ``vx`` the estimate's.  The first sample starts the filters; the
    step is the time since the band's last sample (:func:`band_idle` counts the samples it
    skipped).  Also the safety net's (:mod:`vestim.estimators.safety_net`).
    """
    if state[B_STARTED] > 0.0:
        step = state[B_ELAPSED] + dt
    else:
        step = 0.0
        state[B_PREVIOUS_VY] = vy
        state[B_STARTED] = 1.0
    state[B_ELAPSED] = 0.0
    keep = KINEMATIC_TIME / (KINEMATIC_TIME + step)
    change = vy - state[B_PREVIOUS_VY] - step * (ay - vx * yaw_rate)
    once = keep * (state[B_ONCE] + change)
    state[B_BAND] = keep * (state[B_BAND] + once - state[B_ONCE])
    state[B_ONCE] = once
    state[B_PREVIOUS_VY] = vy
    state[B_DOUBT] = low_pass(state[B_DOUBT], DOUBT_SCALE * state[B_BAND] * state[B_BAND], step, DOUBT_TIME)


@njit(cache=True, error_model="numpy", inline="always")
def band_idle(state, dt):
    """A sample ``dt`` [s] after the previous one that the band does not take (its ay or yaw rate, or the estimate, not finite)."""
    if state[B_STARTED] > 0.0:
        state[B_ELAPSED] += dt


@njit(cache=True, error_model="numpy", inline="always")
def sideslip_std(vx, vy, vx_std, vy_std):
    """First-order standard deviation [rad] of ``atan2(vy, vx)`` (at most :data:`BETA_STD_LIMIT`)."""
    speed_squared = vx * vx + vy * vy
    if not speed_squared > 0.0:
        return BETA_STD_LIMIT
    along, across = vx * vy_std, vy * vx_std
    return min(math.sqrt(along * along + across * across) / speed_squared, BETA_STD_LIMIT)


@njit(cache=True, error_model="numpy", inline="always")
def _longitudinal_stiffness(vehicle, tyre):
    """``sum_i B C D_i F_z,i`` [N per unit slip] at the static loads."""
    total = 0.0
    for wheel in range(WHEEL_COUNT):
        total += tyre[LONG_B + wheel] * tyre[LONG_C + wheel] * tyre[LONG_D + wheel] * vehicle[LOAD_STATIC + wheel]
    return total


@njit(cache=True, error_model="numpy", inline="always")
def sample_std(vehicle, tyre, model, band, row, vx, vy, yaw_rate, own_vx, own_vy, own_r, dt, std):
    """The standard deviations (module docstring) of one sample's estimate ``(vx, vy, yaw_rate)`` into ``std`` (STD_SIZE,).

    ``row``: the sample's measurement row, ``dt`` [s] its time after the previous sample;
    ``own_*``: the estimator's own standard deviations (0: none); ``band``
    (:func:`band_state`) advanced in place.  A non-finite estimate gives NaN (beta_std: its limit).
    """
    ay, measured_yaw_rate, ax = row[M_AY], row[M_YAW_RATE], row[M_AX]
    if math.isfinite(vx) and math.isfinite(vy) and math.isfinite(yaw_rate) and math.isfinite(ay) and math.isfinite(measured_yaw_rate):
        kinematic_band(band, dt, vy, ay, vx, measured_yaw_rate)
    else:
        band_idle(band, dt)
    stiffness_x = _longitudinal_stiffness(vehicle, tyre)
    slip_x = vehicle[MASS] * abs(ax) / stiffness_x if math.isfinite(ax) else 0.0
    rear_lateral = vy + vehicle[WHEEL_X + REAR_WHEEL] * yaw_rate  # v_r = vy - l_r r
    radius_part, slip_part = model[U_WHEEL_RADIUS] * vx, model[U_STIFFNESS] * slip_x * vx
    stiffness_part, cg_part = model[U_STIFFNESS] * rear_lateral, model[U_CG] * yaw_rate
    variance_vx = own_vx * own_vx + model[U_VX_FLOOR] * model[U_VX_FLOOR] + radius_part * radius_part + slip_part * slip_part
    variance_vy = own_vy * own_vy + model[U_VY_FLOOR] * model[U_VY_FLOOR] + stiffness_part * stiffness_part + cg_part * cg_part + band[B_DOUBT]
    variance_r = own_r * own_r + model[U_YAW_RATE_FLOOR] * model[U_YAW_RATE_FLOOR]
    vx_std = model[U_SCALE_VX] * math.sqrt(variance_vx)
    vy_std = model[U_SCALE_VY] * math.sqrt(variance_vy)
    std[STD_VX] = vx_std
    std[STD_VY] = vy_std
    std[STD_YAW_RATE] = model[U_SCALE_YAW_RATE] * math.sqrt(variance_r)
    std[STD_BETA] = sideslip_std(vx, vy, vx_std, vy_std)


@njit(cache=True, error_model="numpy")
def uncertainty_into(vehicle, tyre, model, times, previous_time, rows, estimates, own, band, out):
    """:func:`sample_std` of each sample into ``out`` (n, STD_SIZE).

    ``estimates`` (n, 3) is the estimator's (before the safety net), ``own`` (n, 3) its own
    standard deviations (NaN: none, counted as 0); ``previous_time`` (1,) the time of the sample
    before these (NaN: none), updated; ``band`` (:func:`band_state`) carried over.
    """
    for k in range(times.shape[0]):
        dt = times[k] - previous_time[0] if math.isfinite(previous_time[0]) else 0.0
        previous_time[0] = times[k]
        own_vx = own[k, E_VX] if math.isfinite(own[k, E_VX]) else 0.0
        own_vy = own[k, E_VY] if math.isfinite(own[k, E_VY]) else 0.0
        own_r = own[k, E_YAW_RATE] if math.isfinite(own[k, E_YAW_RATE]) else 0.0
        sample_std(vehicle, tyre, model, band, rows[k], estimates[k, E_VX], estimates[k, E_VY], estimates[k, E_YAW_RATE], own_vx, own_vy, own_r, dt, out[k])


@njit(cache=True, error_model="numpy")
def observer_sample_std(vehicle, tyre, model, band, current, x, dt, std):
    """:func:`sample_std` of an estimator without a covariance (the SMO) at its estimate ``x``: the exported C's step (returns 0)."""
    sample_std(vehicle, tyre, model, band, current, x[E_VX], x[E_VY], x[E_YAW_RATE], 0.0, 0.0, 0.0, dt, std)
    return 0


@njit(cache=True, error_model="numpy")
def filter_sample_std(vehicle, tyre, model, band, current, x, P, dt, std):
    """:func:`sample_std` of a Kalman filter at its estimate ``x`` with covariance ``P``: the exported C's step (returns 0)."""
    sample_std(vehicle, tyre, model, band, current, x[E_VX], x[E_VY], x[E_YAW_RATE], math.sqrt(P[E_VX, E_VX]), math.sqrt(P[E_VY, E_VY]),
               math.sqrt(P[E_YAW_RATE, E_YAW_RATE]), dt, std)  # fmt: skip
    return 0


@njit(cache=True, error_model="numpy")
def after_safety_net(estimator_vy, weights, estimates, out):
    """``out`` (n, STD_SIZE) of the estimator's estimate made that of the safety net's (module docstring), in place.

    ``estimator_vy`` (n,) is the estimator's vy, ``weights`` (n,) the net's weight of it,
    ``estimates`` (n, 3) the net's output.
    """
    for k in range(estimator_vy.shape[0]):
        moved = (1.0 - weights[k]) * estimator_vy[k]
        vy_std = math.sqrt(out[k, STD_VY] * out[k, STD_VY] + moved * moved)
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
        self._band = band_state()
        self._previous_time = np.full(1, np.nan)
        self._std = np.empty(STD_SIZE)

    def apply(self, times: np.ndarray, rows: np.ndarray, arrays) -> None:
        """:func:`uncertainty_into` on the next part: ``arrays.std`` of ``arrays.estimate`` and ``arrays.own_std`` (an :class:`~vestim.estimators.base.EstimateArrays`)."""
        uncertainty_into(self._vehicle, self._tyre, self._model, np.ascontiguousarray(times, dtype=float), self._previous_time,
                         np.ascontiguousarray(rows, dtype=float), arrays.estimate, arrays.own_std, self._band, arrays.std)  # fmt: skip

    def step(self, t: float, row: np.ndarray, estimate: np.ndarray, covariance=None) -> dict:
        """The standard deviations of one sample's ``estimate`` (3,) with the estimator's ``covariance`` (3, 3; None: none): ``{"vx_std": ..., "beta_std": ...}``."""
        dt = t - self._previous_time[0] if math.isfinite(self._previous_time[0]) else 0.0
        self._previous_time[0] = t
        row, estimate = np.ascontiguousarray(row, dtype=float), np.ascontiguousarray(estimate, dtype=float)
        if covariance is None:
            observer_sample_std(self._vehicle, self._tyre, self._model, self._band, row, estimate, dt, self._std)
        else:
            filter_sample_std(self._vehicle, self._tyre, self._model, self._band, row, estimate, np.ascontiguousarray(covariance, dtype=float), dt, self._std)
        return {column: float(value) for column, value in zip(STD_COLUMNS, self._std)}


__all__ = [
    "BETA_STD_LIMIT", "LOW_CONFIDENCE", "UncertaintyTracker", "after_safety_net", "band_idle", "band_state", "check_max_beta_std", "confidence_status", "filter_sample_std",
    "kinematic_band", "low_pass", "observer_sample_std", "sample_std", "sideslip_std", "uncertainty_into",
]  # fmt: skip
