"""`vestim calibrate`: an IMU's mounting and the wheel speeds' delay, measured from the drive itself.

The IMU's accelerometers measure the specific force in their own axes,
``f = R^T (a - g)`` (:mod:`vestim.physics.mounting`).  The drive gives the body's acceleration
without them: ``ax`` is the rate of change of the wheel speed (the wheel that slips least: the
slowest while the car accelerates, the fastest while it brakes, times the wheel radius), ``ay`` is that speed times the yaw rate (the lever arm of ``[imu]`` x, y added), and
at rest or at a steady speed both are zero and ``f`` is gravity alone.  The roll, pitch and yaw of
the mounting are the rotation that best turns these into what the accelerometers read (least
squares over the samples below :data:`MOUNTING_ACCELERATION_LIMIT` and
:data:`MOUNTING_LATERAL_LIMIT`, where the tyres barely slip, the body barely rolls and the
lateral velocity barely changes), both sides through the same low-pass (a local quadratic fit over
:data:`SMOOTHING_WINDOW`).  Gravity fixes roll and pitch on any drive; the yaw needs the car to
brake or accelerate (:data:`YAW_EXCITATION`: else it is reported as not determined and left 0).

What is assumed and so not separated from the mounting: a level road on average (a drive up or
down a long slope reads as pitch), and accelerometer offsets (a constant offset is a tilt to
this fit).

The wheel speeds' delay against the IMU is the lag of the yaw rate the wheels give,
``(omega_rr - omega_rl) R / track_rear`` (or the front axle's), behind the gyro's, beyond the
delay the column map already takes back: the rule of the checks' lag warning
(:func:`vestim.io.log_checks.wheel_speed_lag`, on free-rolling samples, the smaller lag of the
axles that follow the gyro).  The steering's delay is not measured: it
lags the yaw rate by the car's own dynamics too.

Each figure's uncertainty (one sigma) is the spread of the estimate over :data:`BLOCKS`
consecutive blocks of the drive (a jackknife), so it is as large as the drive's own
disagreement with the model, not only its noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vestim.constants import GRAVITY
from vestim.errors import InputError, shown
from vestim.io.log_checks import (
    KINEMATIC_SMOOTHING, LAG_FREE_ROLLING_AX, MOVING_SPEED, CheckSample, free_rolling, smoothed, wheel_speed_lag, wheels_yaw_rate,
)  # fmt: skip
from vestim.physics.mounting import mounting_rotation, yaw_acceleration
from vestim.physics.params import ImuMounting

#: Span [s] of the local quadratic fit that smooths the accelerometers and differentiates the wheel speed alike.
SMOOTHING_WINDOW = 0.5
#: Samples whose reference longitudinal acceleration exceeds this [m/s^2] are left out (the tyres slip, the body pitches).
MOUNTING_ACCELERATION_LIMIT = 4.0
#: Samples whose reference lateral acceleration exceeds this [m/s^2] are left out: in a turn the lateral
#: velocity changes (``ay = dvy/dt + vx r``, and ``ax`` gains ``- vy r``), which the wheel speeds do not show,
#: and that error, correlated with braking in a turn, read as yaw (0.27 deg of it on a CommonRoad drive at 4 m/s^2, 0.03 at 1).
MOUNTING_LATERAL_LIMIT = 1.0
#: Below this speed [m/s] the car is taken to stand (its reference acceleration is zero) unless the wheels turn.
STANDSTILL_SPEED = 0.3
#: The fewest seconds of usable samples a calibration needs.
MINIMUM_SECONDS = 10.0
#: The spread [m/s^2] of the longitudinal acceleration below which the yaw is not determined.
YAW_EXCITATION = 0.5
#: The spread [rad/s] of the yaw rate below which the wheel speeds' delay is not determined.
DELAY_EXCITATION = 0.02
#: The largest delay [s] looked for either way.
LARGEST_DELAY = 0.5
#: Consecutive blocks of the drive the uncertainty is estimated over (a jackknife).
BLOCKS = 10
#: An angle [rad] or a delay [s] more uncertain than these is said to be poorly determined by the drive.
POOR_ANGLE, POOR_DELAY = math.radians(0.5), 0.01


@dataclass(frozen=True)
class MountingCalibration:
    """What `vestim calibrate` measured: the mounting [rad], the wheel speeds' delay [s], each with its one-sigma uncertainty."""

    roll: float
    pitch: float
    yaw: float | None  # None: the drive does not determine it (too little longitudinal acceleration)
    roll_std: float
    pitch_std: float
    yaw_std: float | None
    wheel_delay: float | None  # s, beyond the column map's: None where the drive does not determine it
    wheel_delay_std: float | None
    samples: int  # the samples the mounting was fitted on
    residual: float  # m/s^2, RMS of the accelerometers against the fitted mounting

    def mounting(self, given: ImuMounting | None) -> ImuMounting:
        """The ``[imu]`` table: the position as given, the angles measured (a yaw not determined: 0)."""
        base = ImuMounting() if given is None else given
        return replace(base, roll=self.roll, pitch=self.pitch, yaw=0.0 if self.yaw is None else self.yaw)

    def vehicle_file(self, vehicle_file):
        """``vehicle_file`` with its ``[imu]`` measured."""
        return replace(vehicle_file, imu=self.mounting(vehicle_file.imu))

    def summary(self) -> str:
        def angle(name, value, std):
            poor = " (poorly determined by this drive)" if std > POOR_ANGLE else ""
            return f"{name} {math.degrees(value):+.3f} +- {math.degrees(std):.3f} deg{poor}"

        yaw = "yaw not determined (the drive barely brakes or accelerates): left 0" if self.yaw is None else angle("yaw", self.yaw, self.yaw_std)
        lines = [
            f"IMU mounting: {angle('roll', self.roll, self.roll_std)}, {angle('pitch', self.pitch, self.pitch_std)}, {yaw} "
            f"({self.samples} samples, accelerometers within {self.residual:.3f} m/s^2 RMS of the fit)"
        ]
        if self.wheel_delay is None:
            lines.append("wheel-speed delay not determined (the drive barely turns)")
        else:
            lines.append(
                f"wheel speeds lag the IMU by {1e3 * self.wheel_delay:+.1f} +- {1e3 * self.wheel_delay_std:.1f} ms beyond the column map's delay"
                + (" (poorly determined by this drive)" if self.wheel_delay_std > POOR_DELAY else "")
                + (": add it to their delay in the column map" if abs(self.wheel_delay) > 2.0 * max(self.wheel_delay_std, 0.002) else "")
            )
        return "\n".join(lines)


def calibrate_mounting(log, vehicle, imu: ImuMounting | None = None) -> MountingCalibration:
    """Measure the IMU's mounting and the wheel speeds' delay from ``log`` (read in the IMU's own axes: without ``[imu]``'s angles).

    Parameters
    ----------
    log : Log
        The drive, with ax, ay and the yaw rate as the IMU measures them.
    vehicle : Vehicle
        Its wheel radius and rear track.
    imu : ImuMounting, optional
        The IMU's position (x, y) from the vehicle file: its lever arm is part of what it measures.
    """
    t = log.columns["t"]
    step = float(np.median(np.diff(t)))
    points = max(5, int(round(SMOOTHING_WINDOW / step)) | 1)
    if t.size < 2 * points or t[-1] - t[0] < MINIMUM_SECONDS:
        raise InputError(f"{shown(log.source)}: {t[-1] - t[0]:.1f} s of drive: a calibration needs at least {MINIMUM_SECONDS:g} s")
    measured_x, measured_y = _smooth(log.columns["ax"], points, step), _smooth(log.columns["ay"], points, step)
    speed = _reference_speed(log.columns, vehicle.wheel_radius, measured_x)
    yaw_rate = _smooth(log.columns["yaw_rate"], points, step)
    reference_x = _smooth(speed, points, step, derivative=True)
    reference_y = _smooth(speed, points, step) * yaw_rate
    if imu is not None and (imu.x or imu.y):  # what the IMU measures at its place, not the CG's
        alpha = yaw_acceleration(t, yaw_rate)
        reference_x, reference_y = reference_x - alpha * imu.y - yaw_rate**2 * imu.x, reference_y + alpha * imu.x - yaw_rate**2 * imu.y
    edge = np.zeros(t.size, dtype=bool)
    edge[points:-points] = True  # the fits' ends are one-sided
    used = edge & np.isfinite(reference_x + reference_y + measured_x + measured_y)
    used &= (np.abs(reference_x) < MOUNTING_ACCELERATION_LIMIT) & (np.abs(reference_y) < MOUNTING_LATERAL_LIMIT)
    if np.count_nonzero(used) * step < MINIMUM_SECONDS:
        raise InputError(
            f"{shown(log.source)}: only {np.count_nonzero(used) * step:.1f} s of the drive nearly straight (|ay| < {MOUNTING_LATERAL_LIMIT:g} m/s^2, "
            f"|ax| < {MOUNTING_ACCELERATION_LIMIT:g} m/s^2): a calibration needs {MINIMUM_SECONDS:g} s"
        )
    data = tuple(values[used] for values in (reference_x, reference_y, measured_x, measured_y))
    fits_yaw = float(np.std(data[0])) >= YAW_EXCITATION
    angles, residual = _fit(data, fits_yaw)
    blocks = np.array_split(np.arange(data[0].size), BLOCKS)
    leave_one_out = np.array([_fit(tuple(np.delete(values, block) for values in data), fits_yaw)[0] for block in blocks])
    spread = _jackknife_spread(leave_one_out)
    # free rolling judged on the wheels' own acceleration: the IMU's ax still carries the mounting's gravity here
    delay, delay_std = _wheel_delay(replace(log, columns={**log.columns, "ax": reference_x}), vehicle, step)
    return MountingCalibration(
        roll=float(angles[0]), pitch=float(angles[1]), yaw=float(angles[2]) if fits_yaw else None,
        roll_std=float(spread[0]), pitch_std=float(spread[1]), yaw_std=float(spread[2]) if fits_yaw else None,
        wheel_delay=delay, wheel_delay_std=delay_std, samples=int(data[0].size), residual=residual,
    )  # fmt: skip


def _reference_speed(columns: dict, wheel_radius: float, accelerating: np.ndarray) -> np.ndarray:
    """The car's speed [m/s] from its wheels: the slowest wheel while it accelerates, the fastest while it brakes (the wheel that slips least)."""
    speeds = np.vstack([columns[f"omega_{wheel}"] for wheel in ("fl", "fr", "rl", "rr")]) * wheel_radius
    return np.where(accelerating > 0.0, np.nanmin(speeds, axis=0), np.nanmax(speeds, axis=0))


def _jackknife_spread(leave_one_out: np.ndarray) -> np.ndarray:
    """The jackknife's standard error of an estimate from its leave-one-block-out values (one row per block left out)."""
    count = leave_one_out.shape[0]
    return np.sqrt((count - 1) / count * np.sum((leave_one_out - leave_one_out.mean(axis=0)) ** 2, axis=0))


def _smooth(values: np.ndarray, points: int, step: float, derivative: bool = False) -> np.ndarray:
    """A local quadratic fit over ``points`` samples (Savitzky-Golay): the values, or their rate of change; missing samples bridged."""
    from scipy.signal import savgol_filter

    finite = np.isfinite(values)
    if not finite.all():
        index = np.arange(values.size)
        values = np.interp(index, index[finite], values[finite])
    return savgol_filter(values, points, polyorder=2, deriv=1 if derivative else 0, delta=step)


def _fit(data: tuple, fits_yaw: bool) -> tuple[np.ndarray, float]:
    """The roll, pitch, yaw [rad] that turn the reference accelerations (and gravity) into the measured ones best; the residual's RMS."""
    from scipy.optimize import least_squares

    reference_x, reference_y, measured_x, measured_y = data
    gravity = np.full(reference_x.size, GRAVITY)

    def residuals(angles):
        roll, pitch, yaw = angles if fits_yaw else (*angles, 0.0)
        turned = mounting_rotation(roll, pitch, yaw).T @ np.vstack([reference_x, reference_y, gravity])
        return np.concatenate([turned[0] - measured_x, turned[1] - measured_y])

    start = np.zeros(3 if fits_yaw else 2)
    start[:2] = np.arcsin(np.clip(np.mean(measured_y) / GRAVITY, -0.7, 0.7)), -np.arcsin(np.clip(np.mean(measured_x) / GRAVITY, -0.7, 0.7))
    solution = least_squares(residuals, start, method="lm")
    angles = np.append(solution.x, 0.0) if not fits_yaw else solution.x
    return angles, float(np.sqrt(np.mean(solution.fun**2)))


def _wheel_delay(log, vehicle, step: float) -> tuple[float | None, float | None]:
    """The lag [s] of the wheels' yaw rate behind the gyro's and its jackknife spread; None where the drive does not show it.

    The rule of the checks' lag warning (:func:`vestim.io.log_checks.wheel_speed_lag`): on the
    samples where the wheels roll freely (|ax| below :data:`~vestim.io.log_checks.LAG_FREE_ROLLING_AX`),
    both signals smoothed alike, the smaller lag of the axles whose yaw rate follows the gyro's
    (a delay of the bus is every wheel's; a driven axle's slip adds a lag of its own).
    """
    sample = CheckSample.of(log)
    gyro = log.columns["yaw_rate"]
    if float(np.nanstd(gyro)) < DELAY_EXCITATION:
        return None, None
    points = max(1, int(round(KINEMATIC_SMOOTHING / step)))
    rolling = free_rolling(sample, vehicle.wheel_radius, LAG_FREE_ROLLING_AX) & (sample.columns["omega_rl"] * vehicle.wheel_radius > MOVING_SPEED)
    steady = np.where(rolling, smoothed(gyro, points), np.nan)
    wheels = [(smoothed(wheel, points), axle) for wheel, axle in wheels_yaw_rate(log.columns, vehicle)]
    found = wheel_speed_lag(log.columns["t"], steady, wheels, LARGEST_DELAY)
    if found is None:
        return None, None
    leave_one_out = []
    for block in np.array_split(np.arange(gyro.size), BLOCKS):  # a block left out of the correlation, the rest keeping its times
        left_out = steady.copy()
        left_out[block] = np.nan
        again = wheel_speed_lag(log.columns["t"], left_out, wheels, LARGEST_DELAY)
        if again is not None:
            leave_one_out.append(again[0])
    if len(leave_one_out) < 2:  # no spread to state: not determined
        return None, None
    spread = float(_jackknife_spread(np.array(leave_one_out)))
    return float(found[0]), max(spread, 0.25 * step)


__all__ = ["MountingCalibration", "calibrate_mounting"]
