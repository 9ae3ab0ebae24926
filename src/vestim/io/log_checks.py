"""Consistency checks of a log against the vehicle: the unit and sign mistakes one signal alone does not show.

The checks take a :class:`vestim.io.logs.Log` (its ``columns`` and ``source``; not imported
here, which would be an import cycle with :mod:`vestim.io.logs`) and two numbers of the
vehicle, ``wheel_radius`` and ``wheelbase``, read as attributes (any object that has them
will do: vestim.io does not depend on the physics).
Long logs are checked on :data:`CHECK_SAMPLES` to twice as many evenly spaced samples
(:class:`CheckSample`, which gathers them a part of a log at a time).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from vestim.errors import InputError, VestimWarning, shown
from vestim.layout import WHEELS

#: Wheel speeds whose scale differs from the vehicle speed by more than this are questioned:
#: refused when the scale is close to a unit's factor (a unit mistake), else warned about.
WHEEL_SCALE_TOLERANCE = 0.06
#: What the consistency checks do (``--checks``): ``strict`` refuses every disagreement, ``warn``
#: refuses only what a unit or sign mistake explains and warns about the rest, ``off`` checks nothing.
CHECK_MODES = ("strict", "warn", "off")
#: The default of ``--checks``.
DEFAULT_CHECKS = "warn"


def check_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`CHECK_MODES`, else a one-line :class:`InputError`."""
    if mode not in CHECK_MODES:
        raise InputError(f"checks must be one of {', '.join(CHECK_MODES)}, got {mode!r}")
    return mode
#: Window [s] over which wheel-speed changes are compared with the integral of ax.
WHEEL_CHECK_WINDOW = 0.5
#: Fewest usable samples for a consistency check; fewer and the check is skipped.
CONSISTENCY_MIN_SAMPLES = 50
#: The consistency checks look at about this many evenly spaced samples of a long log.
CHECK_SAMPLES = 200_000
#: Below this median ratio of measured to kinematic yaw rate, steer is taken for degrees or a steering-wheel angle.
STEER_GAIN_LOW = 0.1
#: Above this median ratio of yaw rate to ay / v, the yaw rate is taken for deg/s.
YAW_RATIO_HIGH = 10.0


#: The columns the checks read (the reference vx where the log has it).
CHECKED_COLUMNS = ("t", "ay", "yaw_rate", "steer", *(f"omega_{w}" for w in WHEELS), "vx")


class CheckSample:
    """Evenly spaced samples of a log for the consistency checks, gathered a part at a time (:meth:`add`).

    Every ``stride``-th sample of :data:`CHECKED_COLUMNS`, and the integral of ``ax`` over time
    (trapezoids at every sample, not only the kept ones).  The stride doubles whenever more
    than twice :data:`CHECK_SAMPLES` are kept, so a log of any length keeps at most that many.
    """

    def __init__(self, source: str):
        self.source = source
        self.stride = 1
        self.count = 0  # samples seen
        self.columns = {}  # name -> list of kept arrays, joined by :meth:`finish`
        self._integral, self._last = 0.0, None  # integral of ax up to the last sample seen, and that sample's (t, ax)

    @classmethod
    def of(cls, log) -> "CheckSample":
        """The sample of a whole log."""
        sample = cls(log.source)
        sample.add(log.columns)
        return sample.finish()

    def add(self, columns: dict) -> None:
        """Take the next part of the log (its columns, name -> array)."""
        t, ax = np.asarray(columns["t"], dtype=float), np.asarray(columns["ax"], dtype=float)
        if t.size == 0:
            return
        previous_t, previous_ax = (t[0], ax[0]) if self._last is None else self._last
        times, values = np.concatenate(([previous_t], t)), np.concatenate(([previous_ax], ax))
        integral = self._integral + np.cumsum(0.5 * (values[1:] + values[:-1]) * np.diff(times))
        self._integral, self._last = float(integral[-1]), (float(t[-1]), float(ax[-1]))
        picked = slice((-self.count) % self.stride, None, self.stride)
        for name in CHECKED_COLUMNS:  # copies: a view would keep the whole part alive
            if name in columns:
                self.columns.setdefault(name, []).append(np.asarray(columns[name], dtype=float)[picked].copy())
        self.columns.setdefault("ax_integral", []).append(integral[picked].copy())
        self.count += t.size
        while sum(part.size for part in self.columns["t"]) > 2 * CHECK_SAMPLES:
            self._thin()

    def _thin(self) -> None:
        """Keep every other kept sample (those of the doubled stride: the first sample is always kept)."""
        for name, parts in self.columns.items():
            joined = np.concatenate(parts)
            self.columns[name] = [joined[::2]]
        self.stride *= 2

    def finish(self) -> "CheckSample":
        """Join the kept parts (after the last :meth:`add`)."""
        self.columns = {name: np.concatenate(parts) for name, parts in self.columns.items()}
        return self

    def __len__(self) -> int:
        return int(self.columns["t"].size) if "t" in self.columns else 0


def _mean_wheel_speed(sample: CheckSample) -> np.ndarray:
    wheels = [sample.columns[f"omega_{w}"] for w in WHEELS]
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows give NaN, which the checks skip
        return np.nanmean(np.column_stack(wheels), axis=1)


def _wheel_scale(sample: CheckSample, omega: np.ndarray, wheel_radius: float) -> tuple[float | None, str]:
    """The scale of the wheel speeds ``omega`` against the vehicle speed (:func:`check_wheel_speed_units`) and its evidence.

    None (and "") with too few usable samples.
    """
    t = sample.columns["t"]
    if "vx" in sample.columns:
        speed = sample.columns["vx"]
        usable = np.isfinite(speed) & np.isfinite(omega) & (speed > 3.0)
        if np.count_nonzero(usable) < CONSISTENCY_MIN_SAMPLES:
            return None, ""
        return float(np.median(omega[usable] * wheel_radius / speed[usable])), "the reference vx"
    integral = sample.columns["ax_integral"]
    ends = np.searchsorted(t, t + WHEEL_CHECK_WINDOW)
    inside = ends < t.size
    starts, ends = np.flatnonzero(inside), ends[inside]
    speed_change = integral[ends] - integral[starts]
    with np.errstate(invalid="ignore", over="ignore"):
        wheel_change = (omega[ends] - omega[starts]) * wheel_radius
        usable = np.isfinite(speed_change) & np.isfinite(wheel_change) & (np.abs(speed_change) > 0.5)
        if np.count_nonzero(usable) < CONSISTENCY_MIN_SAMPLES:
            return None, ""
        scale = float(np.sum(wheel_change[usable] * speed_change[usable]) / np.sum(speed_change[usable] ** 2))
    return scale, "the integral of ax"


def _refuse_signless_wheels(sample: CheckSample, wheel_radius: float) -> None:
    """A one-line error for a wheel whose speed has the opposite sign of the vehicle speed (a sign-flipped column).

    Or for wheel speeds about zero while the car moves (no signal, or wheels of opposite signs).
    """
    for wheel in WHEELS:
        column = sample.columns[f"omega_{wheel}"]
        scale, evidence = _wheel_scale(sample, column, wheel_radius)
        if scale is not None and scale < -WHEEL_SCALE_TOLERANCE:
            raise InputError(
                f"{shown(sample.source)}: column 'omega_{wheel}' has the opposite sign of the vehicle speed (factor {scale:.3f} from {evidence}): "
                "a sign-flipped wheel speed (sign = -1 in a column map)"
            )
    scale, evidence = _wheel_scale(sample, _mean_wheel_speed(sample), wheel_radius)
    if scale is not None and abs(scale) <= WHEEL_SCALE_TOLERANCE:
        raise InputError(
            f"{shown(sample.source)}: columns 'omega_*' are about zero while the vehicle moves (factor {scale:.3f} from {evidence}): "
            "the wheel speeds carry no signal (a wrong column, or wheels of opposite signs)"
        )


def check_wheel_speed_units(log, wheel_radius: float, mode: str = DEFAULT_CHECKS) -> None:
    """Refuse wheel speeds whose scale says m/s, km/h, mph, rpm or deg/s rather than rad/s (``log``: a Log or its :class:`CheckSample`).

    With a reference ``vx`` in the log the scale is ``s = median(mean wheel speed * R / vx)``;
    without one it is the least-squares slope of the change of ``mean wheel speed * R`` over
    0.5 s windows against the integral of ``ax`` over the same windows (windows with at least
    0.5 m/s of speed change).  Wheel speeds in rad/s give ``s`` close to 1 (slip is a few
    percent); a unit mistake gives ``R`` (m/s), ``3.6 R`` (km/h) and so on.  A scale that is
    neither (a wheel radius a few percent off, an ax bias over a long drive) is refused in
    ``strict`` mode and warned about (:class:`~vestim.errors.VestimWarning`) in ``warn`` mode.
    A wheel whose scale is negative (a sign-flipped column), and wheel speeds about zero while
    the vehicle moves, are refused in both; a scale that is not finite (the check cannot
    conclude) is warned about.
    """
    if check_mode(mode) == "off":
        return
    sample = log if isinstance(log, CheckSample) else CheckSample.of(log)
    _refuse_signless_wheels(sample, wheel_radius)
    scale, evidence = _wheel_scale(sample, _mean_wheel_speed(sample), wheel_radius)
    if scale is None or abs(scale - 1.0) <= WHEEL_SCALE_TOLERANCE:
        return
    if not math.isfinite(scale):
        message = f"{shown(sample.source)}: the wheel-speed unit check cannot conclude (the scale from {evidence} is not finite); going on"
        warnings.warn(message, VestimWarning, stacklevel=2)
        return
    candidates = {"m/s": wheel_radius, "km/h": 3.6 * wheel_radius, "mph": 2.23694 * wheel_radius, "rpm": 60 / (2 * math.pi), "deg/s": 180 / math.pi}
    unit, expected = min(candidates.items(), key=lambda item: abs(math.log(scale / item[1])))
    if abs(scale / expected - 1.0) <= WHEEL_SCALE_TOLERANCE:
        raise InputError(
            f"{shown(sample.source)}: columns 'omega_*' look like {unit}, not rad/s (wheel speed x radius / speed = {scale:.3f} from {evidence}); "
            f"map them in a column map: unit = \"{unit}\""
        )
    if mode == "strict":
        raise InputError(
            f"{shown(sample.source)}: columns 'omega_*' disagree with the vehicle speed by a factor {scale:.3f} (from {evidence}): "
            "check their unit and the vehicle's wheel_radius"
        )
    direction, radius = ("below", "too small") if scale < 1.0 else ("above", "too large")
    cause = "or an ax bias" if evidence == "the integral of ax" else "or the tyres' rolling radius differs from it"
    warnings.warn(
        f"{shown(sample.source)}: wheel speeds x wheel_radius are {abs(scale - 1.0):.1%} {direction} {evidence} (factor {scale:.3f}): "
        f"wheel_radius {radius}, {cause}; going on (--checks strict refuses this)",
        VestimWarning, stacklevel=2,
    )  # fmt: skip


def check_consistency(log, vehicle, mode: str = DEFAULT_CHECKS) -> None:
    """Refuse logs whose signals disagree in a way only a unit or sign mistake explains (``mode``: :data:`CHECK_MODES`).

    - wheel speeds: see :func:`check_wheel_speed_units`;
    - yaw rate against ``ay / v`` in turns (deg/s reads about 57 times too large), and their signs;
    - steer against the kinematic yaw rate ``v delta / L`` (degrees, or a steering-wheel angle,
      read far too large), and their signs.

    ``log`` is a Log or its :class:`CheckSample`.  ``vehicle`` is used for its ``wheel_radius``
    [m] and ``wheelbase`` [m] only.  The sign and deg/s checks refuse in ``strict`` and ``warn``
    mode alike; ``off`` checks nothing.
    """
    if check_mode(mode) == "off":
        return
    sample = log if isinstance(log, CheckSample) else CheckSample.of(log)
    check_wheel_speed_units(sample, vehicle.wheel_radius, mode)
    omega = _mean_wheel_speed(sample)
    speed = sample.columns["vx"] if "vx" in sample.columns else omega * vehicle.wheel_radius
    yaw_rate, ay, steer = (sample.columns[name] for name in ("yaw_rate", "ay", "steer"))
    turning = np.isfinite(speed) & np.isfinite(yaw_rate) & np.isfinite(ay) & (speed > 5.0) & (np.abs(ay) > 1.0) & (np.abs(yaw_rate) > 0.02)
    if np.count_nonzero(turning) >= CONSISTENCY_MIN_SAMPLES:
        ratio = np.median(yaw_rate[turning] * speed[turning] / ay[turning])
        if ratio < 0:
            raise InputError(f"{shown(sample.source)}: columns 'yaw_rate' and 'ay' have opposite signs in turns: one uses another axis convention (sign = -1 in a column map)")
        if ratio > YAW_RATIO_HIGH:
            raise InputError(f"{shown(sample.source)}: column 'yaw_rate' is {ratio:.1f} times ay / speed in turns: it looks like deg/s (map it in a column map: unit = \"deg/s\")")
    steering = np.isfinite(speed) & np.isfinite(yaw_rate) & np.isfinite(steer) & (speed > 5.0) & (np.abs(steer) > 0.005) & (np.abs(yaw_rate) > 0.02)
    if np.count_nonzero(steering) >= CONSISTENCY_MIN_SAMPLES:
        gain = np.median(yaw_rate[steering] * vehicle.wheelbase / (speed[steering] * steer[steering]))
        if gain < 0:
            raise InputError(f"{shown(sample.source)}: columns 'steer' and 'yaw_rate' have opposite signs: one uses another axis convention (sign = -1 in a column map)")
        if gain < STEER_GAIN_LOW:
            raise InputError(
                f"{shown(sample.source)}: column 'steer' is {1 / gain:.0f} times the road-wheel angle the yaw rate implies: it looks like degrees or a "
                "steering-wheel angle (map it in a column map: unit = \"deg\", steering_ratio)"
            )
