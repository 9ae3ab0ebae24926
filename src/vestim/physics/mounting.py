"""Accelerations measured away from the CG, moved to it (rigid body, planar).

A point ``p = (x, y)`` of the body (from the CG, ISO 8855 body axes) accelerates as
``a_p = a_cg + r_dot z x p + r z x (r z x p)``, so with the yaw rate ``r`` and the yaw
acceleration ``r_dot``::

    ax_cg = ax_p + r_dot y + r^2 x
    ay_cg = ay_p - r_dot x + r^2 y

The model's ax, ay (eqs 36-37) are those of the CG.  The yaw acceleration of a log comes from
its measured yaw rate: a local quadratic fit over :data:`YAW_ACCELERATION_WINDOW`
(Savitzky-Golay), since a plain difference of a noisy yaw rate at 1 kHz is too noisy.
"""

from __future__ import annotations

import numpy as np

#: Span [s] of the local fit that differentiates a measured yaw rate.
YAW_ACCELERATION_WINDOW = 0.05


def acceleration_at_cg(ax, ay, yaw_rate, yaw_acceleration, x: float, y: float):
    """``(ax_cg, ay_cg)`` [m/s^2] from accelerations measured at ``(x, y)`` [m] from the CG (module docstring)."""
    squared = yaw_rate * yaw_rate
    return ax + yaw_acceleration * y + squared * x, ay - yaw_acceleration * x + squared * y


def yaw_acceleration(t: np.ndarray, yaw_rate: np.ndarray, window: float = YAW_ACCELERATION_WINDOW, points: int | None = None, order: int = 2) -> np.ndarray:
    """d(yaw rate)/dt [rad/s^2] of a measured yaw rate: a local polynomial fit (Savitzky-Golay) of degree ``order``.

    Over ``window`` seconds, or over ``points`` samples where given.  The fit assumes evenly
    spaced samples (their median step); missing samples are bridged by linear interpolation for
    the fit and stay NaN in the result.
    """
    from scipy.signal import savgol_filter

    t, yaw_rate = np.asarray(t, dtype=float), np.asarray(yaw_rate, dtype=float)
    if t.size < 3:
        return np.zeros_like(yaw_rate)
    step = float(np.median(np.diff(t)))
    points = max(3, int(round(window / step)) | 1) if points is None else points  # odd
    points = min(points, t.size if t.size % 2 else t.size - 1)
    finite = np.isfinite(yaw_rate)
    if not finite.any():
        return np.full_like(yaw_rate, np.nan)
    bridged = yaw_rate if finite.all() else np.interp(t, t[finite], yaw_rate[finite])
    derivative = savgol_filter(bridged, points, polyorder=min(order, points - 1), deriv=1, delta=step)
    derivative[~finite] = np.nan
    return derivative


__all__ = ["YAW_ACCELERATION_WINDOW", "acceleration_at_cg", "yaw_acceleration"]
