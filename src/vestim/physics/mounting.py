"""Accelerations measured away from the CG, moved to it (rigid body, planar).

A point ``p = (x, y)`` of the body (from the CG, ISO 8855 body axes) accelerates as
``a_p = a_cg + r_dot z x p + r z x (r z x p)``, so with the yaw rate ``r`` and the yaw
acceleration ``r_dot``::

    ax_cg = ax_p + r_dot y + r^2 x
    ay_cg = ay_p - r_dot x + r^2 y

An IMU turned against the body (roll, pitch, yaw of its mounting, :func:`imu_to_body`) is
turned back first, and gravity taken out through the mounting: the specific force it measures
is ``f_imu = R^T (a - g)`` with ``R = R_z(yaw) R_y(pitch) R_x(roll)`` (IMU axes to body axes)
and, on a level road, the body's ``a - g = (ax, ay, g)``.  Its x, y channels are two equations
in ax, ay: solved exactly, no z channel needed.  The yaw rate is the body's ``r`` seen by the
turned z gyro, ``r R_zz``.

The model's ax, ay (eqs 36-37) are those of the CG.  The yaw acceleration of a log comes from
its measured yaw rate: a local quadratic fit over :data:`YAW_ACCELERATION_WINDOW`
(Savitzky-Golay), since a plain difference of a noisy yaw rate at 1 kHz is too noisy.
"""

from __future__ import annotations

import numpy as np

from vestim.constants import GRAVITY

#: Span [s] of the local fit that differentiates a measured yaw rate.
YAW_ACCELERATION_WINDOW = 0.05


def mounting_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The rotation ``R = R_z(yaw) R_y(pitch) R_x(roll)`` from an IMU's axes to the body's (3 x 3)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])  # fmt: skip


def imu_to_body(ax_imu, ay_imu, yaw_rate_imu, roll: float, pitch: float, yaw: float, gravity: float = GRAVITY):
    """``(ax, ay, yaw_rate)`` of the body from an IMU's x, y accelerometers and z gyro turned by ``roll, pitch, yaw`` [rad] (module docstring)."""
    transposed = mounting_rotation(roll, pitch, yaw).T  # body -> IMU
    plane = transposed[:2, :2]
    determinant = plane[0, 0] * plane[1, 1] - plane[0, 1] * plane[1, 0]
    bx = np.asarray(ax_imu, dtype=float) - transposed[0, 2] * gravity
    by = np.asarray(ay_imu, dtype=float) - transposed[1, 2] * gravity
    ax = (plane[1, 1] * bx - plane[0, 1] * by) / determinant
    ay = (plane[0, 0] * by - plane[1, 0] * bx) / determinant
    return ax, ay, np.asarray(yaw_rate_imu, dtype=float) / transposed[2, 2]


def body_to_imu(ax, ay, yaw_rate, roll: float, pitch: float, yaw: float, gravity: float = GRAVITY):
    """What an IMU turned by ``roll, pitch, yaw`` measures of the body's ``ax, ay, yaw_rate`` on a level road: ``(ax, ay, az, yaw_rate)`` in its axes."""
    transposed = mounting_rotation(roll, pitch, yaw).T
    force = transposed @ np.vstack([np.asarray(ax, dtype=float), np.asarray(ay, dtype=float), np.full(np.shape(ax), gravity)])
    return force[0], force[1], force[2], transposed[2, 2] * np.asarray(yaw_rate, dtype=float)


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


__all__ = ["YAW_ACCELERATION_WINDOW", "acceleration_at_cg", "body_to_imu", "imu_to_body", "mounting_rotation", "yaw_acceleration"]
