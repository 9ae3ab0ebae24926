"""Bounds and health of every estimate: no NaN or inf ever leaves an estimator.

Every estimator (SMO, EKF, UKF; batch and streaming) applies the same rules at each sample
and reports what it did in a per-sample ``status``:

``skipped``
    The sample's measurement row has a NaN or inf, or a value no car can produce
    (:func:`plausible`: an acceleration beyond ``ACCELERATION_BOUND``, a yaw rate beyond
    ``YAW_RATE_BOUND``, a wheel speed beyond ``WHEEL_SPEED_BOUND``, a steer angle beyond
    ``STEER_BOUND``, a friction outside ``[0, FRICTION_BOUND]``): it is not used.  The SMO holds its
    estimate; the Kalman filters hold theirs and their covariance.  (`vestim estimate` and
    `vestim compare` hold a missing signal's last value before this, and say ``held:...``.)
``reset``
    The estimate became NaN or inf (it cannot with finite inputs of sane size, but huge
    ones overflow): it restarts from the measurement, as at the first sample (vx from the
    mean wheel speed, vy = 0, the measured yaw rate), a Kalman filter with its initial
    covariance too.
``clamped``
    The estimate left the bounds below and was put back on them.
``covariance-reset``
    A Kalman filter's covariance lost finiteness or positive definiteness (rounding in
    ``P - K S K^T``): it restarts from the initial covariance, the state kept.

Bounds of the estimate (beyond any road vehicle; documented in docs/reliability.md):
``|vx| <= VX_BOUND``, ``|vy| <= VY_BOUND``, ``|r| <= YAW_RATE_BOUND``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from vestim.estimators.small_linalg import cholesky_lower

from vestim.layout import E_VX, E_VY, E_YAW_RATE, M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE

#: Bound of the longitudinal velocity estimate [m/s] (360 km/h).
VX_BOUND = 100.0
#: Bound of the lateral velocity estimate [m/s].
VY_BOUND = 30.0
#: Bound of the yaw rate estimate [rad/s].
YAW_RATE_BOUND = 5.0

#: Plausibility bounds of a measurement row: beyond them a sample is not used.
ACCELERATION_BOUND = 50.0  # m/s^2, |ax|, |ay| (5 g)
WHEEL_SPEED_BOUND = 2000.0  # rad/s, |omega| (a 0.3 m wheel at 600 m/s)
STEER_BOUND = 1.2  # rad, |front road-wheel angle| (69 deg)
FRICTION_BOUND = 3.0  # -, friction known to the estimator, in [0, FRICTION_BOUND]

# --- status flags, one bit each ---
FLAG_SKIPPED = 1
FLAG_RESET = 2
FLAG_CLAMPED = 4
FLAG_COVARIANCE_RESET = 8
#: Status label of each flag, in the order they are joined (``"reset+clamped"``).
FLAG_LABELS = ((FLAG_SKIPPED, "skipped"), (FLAG_RESET, "reset"), (FLAG_CLAMPED, "clamped"), (FLAG_COVARIANCE_RESET, "covariance-reset"))


@njit(cache=True, inline="always")
def all_finite(values):
    """True if every entry of the 1-D array ``values`` is finite."""
    for value in values:
        if not math.isfinite(value):
            return False
    return True


@njit(cache=True, inline="always")
def plausible(measurement):
    """True if the measurement row is finite and within the plausibility bounds of this module.

    Written as comparisons that a NaN fails (``abs(nan) <= b`` is false), so one pass
    checks finiteness and bounds; the friction entries have no other use for a NaN test.
    """
    within = (
        abs(measurement[M_AX]) <= ACCELERATION_BOUND
        and abs(measurement[M_AY]) <= ACCELERATION_BOUND
        and abs(measurement[M_YAW_RATE]) <= YAW_RATE_BOUND
        and abs(measurement[M_STEER]) <= STEER_BOUND
    )
    for wheel in range(4):
        within = within and abs(measurement[M_OMEGA + wheel]) <= WHEEL_SPEED_BOUND
        within = within and 0.0 <= measurement[M_MU + wheel] <= FRICTION_BOUND
    return within


@njit(cache=True, inline="always")
def _clamp(value, bound):
    return min(max(value, -bound), bound)


@njit(cache=True, inline="always")
def _restart(measurement, wheel_radius):
    """The estimate ``(vx, vy, yaw_rate)`` from the measurement, as at a first sample; a NaN becomes 0."""
    mean_speed = 0.25 * (measurement[M_OMEGA] + measurement[M_OMEGA + 1] + measurement[M_OMEGA + 2] + measurement[M_OMEGA + 3])
    vx = mean_speed * wheel_radius
    yaw_rate = measurement[M_YAW_RATE]
    return (0.0 if math.isnan(vx) else vx), 0.0, (0.0 if math.isnan(yaw_rate) else yaw_rate)  # +-inf is clamped by the caller


@njit(cache=True, inline="always")
def guard_state(vx, vy, yaw_rate, measurement, wheel_radius):
    """Restart a non-finite estimate from ``measurement`` and clamp it to the bounds.

    The estimate as three numbers, state in and state out (a compiled caller keeps them in
    registers): returns ``(vx, vy, yaw_rate, flags)``, the flags (:data:`FLAG_RESET`,
    :data:`FLAG_CLAMPED`) saying what was done, 0 if nothing.
    """
    if abs(vx) <= VX_BOUND and abs(vy) <= VY_BOUND and abs(yaw_rate) <= YAW_RATE_BOUND:
        return vx, vy, yaw_rate, 0  # the common case: finite and inside (a NaN fails every comparison)
    flags = 0
    if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(yaw_rate)):
        flags |= FLAG_RESET
        vx, vy, yaw_rate = _restart(measurement, wheel_radius)
    clamped_vx, clamped_vy, clamped_yaw_rate = _clamp(vx, VX_BOUND), _clamp(vy, VY_BOUND), _clamp(yaw_rate, YAW_RATE_BOUND)
    if clamped_vx != vx or clamped_vy != vy or clamped_yaw_rate != yaw_rate:
        flags |= FLAG_CLAMPED
    return clamped_vx, clamped_vy, clamped_yaw_rate, flags


@njit(cache=True, inline="always")
def guard_estimate(estimate, measurement, wheel_radius):
    """:func:`guard_state` on an estimate array ``(vx, vy, yaw_rate, ...)``, in place; returns the flags."""
    vx, vy, yaw_rate, flags = guard_state(estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE], measurement, wheel_radius)
    if flags:
        estimate[E_VX] = vx
        estimate[E_VY] = vy
        estimate[E_YAW_RATE] = yaw_rate
    return flags


@njit(cache=True)
def is_positive_definite(P):
    """True if the symmetric matrix ``P`` is finite and positive definite (a Cholesky attempt, :func:`~vestim.estimators.small_linalg.cholesky_lower`)."""
    return cholesky_lower(P, np.zeros(P.shape), 1.0)


def status_labels(flags: np.ndarray):
    """Per-sample status (``"ok"`` or flag labels joined by ``+``) as a pandas.Categorical."""
    import pandas as pd

    flags = np.asarray(flags)
    if not flags.any():  # the common case, without a sort
        codes, labels = np.zeros(flags.shape[0], dtype=np.int8), ("ok",)
    else:
        values, codes = np.unique(flags, return_inverse=True)
        labels = tuple(flag_label(int(value)) for value in values)
    # the codes index the labels by construction: no validation pass
    return pd.Categorical.from_codes(codes.reshape(-1), dtype=_status_dtype(labels), validate=False)


@functools.lru_cache(maxsize=64)
def _status_dtype(labels: tuple):
    """The categorical dtype of a set of status labels, made once: pandas takes ~0.15 ms to build one."""
    import pandas as pd

    return pd.CategoricalDtype(list(labels))


def flag_label(flags: int) -> str:
    """The status label of a set of flags: ``"ok"`` for none."""
    return "+".join(label for flag, label in FLAG_LABELS if flags & flag) or "ok"


__all__ = [name for name in dir() if name.isupper()] + ["all_finite", "flag_label", "guard_estimate", "guard_state", "is_positive_definite", "plausible", "status_labels"]
