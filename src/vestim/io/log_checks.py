"""Consistency checks of a log against the vehicle: the unit and sign mistakes one signal alone does not show.

The checks take a :class:`vestim.io.logs.Log` (its ``columns`` and ``source``; not imported
here, which would be an import cycle with :mod:`vestim.io.logs`) and two numbers of the
vehicle, ``wheel_radius``, ``wheelbase`` and ``track_rear``, read as attributes (any object that has them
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
#: The longer window [s] of a drive that barely accelerates (changes of at least 0.3 m/s over it) ...
GENTLE_CHECK_WINDOW = 3.0
#: ... used only where the wheels' changes follow the integral's this well (their correlation): on the `low-speed-steer`
#: drive (4 m/s, full lock) they do not, and the scale of 0.109 read as rad/s declared rpm.
GENTLE_CHECK_CORRELATION = 0.9
#: A kinematic check (:func:`check_kinematics`) concludes on at least this many seconds of the drive moving (else it says why it did not).
KINEMATIC_MIN_SECONDS = 3.0
#: ... and where the two signals it compares agree at least this well (their correlation, means removed).
KINEMATIC_MIN_CORRELATION = 0.5
#: A scale that is no unit mistake's is warned about only where the two agree this well in shape: wheels that slip
#: (split friction, wheel spin) make the wheels' yaw rate a third of the gyro's on the `paper` drive, at a correlation of 0.66.
KINEMATIC_SCALE_CORRELATION = 0.9
#: Above this speed [m/s] the kinematic checks use a sample.
MOVING_SPEED = 3.0
#: A factor within this fraction of a unit mistake's is taken for it.
FACTOR_TOLERANCE = 0.1
#: A sign or a unit mistake is refused where the two signals agree this well in shape (a correlation this large); below it, warned about.
#: The notebook's braking in a turn on split friction gave the rear wheels' yaw rate against the gyro's -0.5 before the
#: free-rolling samples were picked: slip read as a sign mistake.
KINEMATIC_REFUSE_CORRELATION = 0.8
#: The yaw rate's scale against the wheels' is warned about beyond a factor 1 + this either way: on vestim's `wet` scenario
#: (a correct log) the slipping rear wheels' yaw rate reads 1/0.753 of the gyro's, which a band of 1.25 called a mistake.
YAW_SCALE_TOLERANCE = 0.5
#: The span [s] both signals of a kinematic check are smoothed over (the wheels' yaw rate is noisy: a few hundredths of a rad/s).
KINEMATIC_SMOOTHING = 0.2
#: The wheels roll nearly freely below this longitudinal acceleration [m/s^2] ...
FREE_ROLLING_AX = 1.0
#: ... and where every wheel is within this fraction of the median of the four (a turn at 1.5 m of track spreads them by about r b / v).
WHEEL_SPREAD = 0.05
#: Wheel speeds later than this [s] against the gyro are warned about.  The wheels' own dynamics make a lag too: up to 34 ms
#: on the 42 CommonRoad drives of the generalization family and vestim's scenarios (braking in a turn on a wet road), 2-9 ms
#: dry; a bus delay of 40 ms reads 42 ms (benchmarks/real_car_inputs.py).  A thin margin: a delay below it goes unsaid.
LAG_WARNING = 0.035
#: The largest lag [s] looked for.
LAG_SEARCH = 0.3
#: The lag is measured where the wheels roll more freely still (|ax| below this [m/s^2]): braking on a wet road, the wheels'
#: slip makes their yaw rate lag the gyro's by 50 ms on vestim's `wet` scenario at |ax| < 1, 11 ms at |ax| < 0.5.
LAG_FREE_ROLLING_AX = 0.5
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
    for window, least_change, agreement in ((WHEEL_CHECK_WINDOW, 0.5, None), (GENTLE_CHECK_WINDOW, 0.3, GENTLE_CHECK_CORRELATION)):  # a gentle drive: longer windows
        ends = np.searchsorted(t, t + window)
        inside = ends < t.size
        starts, ends = np.flatnonzero(inside), ends[inside]
        speed_change = integral[ends] - integral[starts]
        with np.errstate(invalid="ignore", over="ignore"):
            wheel_change = (omega[ends] - omega[starts]) * wheel_radius
            usable = np.isfinite(speed_change) & np.isfinite(wheel_change) & (np.abs(speed_change) > least_change)
            if np.count_nonzero(usable) >= CONSISTENCY_MIN_SAMPLES:
                x, y = speed_change[usable], wheel_change[usable]
                if agreement is not None and not abs(np.dot(x, y)) >= agreement * math.sqrt(np.dot(x, x) * np.dot(y, y)):
                    return None, ""  # the longer windows' changes do not follow each other: nothing to conclude from
                return float(np.dot(y, x) / np.dot(x, x)), "the integral of ax"
    return None, ""


def _refuse_signless_wheels(sample: CheckSample, wheel_radius: float) -> None:
    """A one-line error for a wheel whose speed has the opposite sign of the vehicle speed (a sign-flipped column).

    Or for wheel speeds about zero while the car moves (no signal, or wheels of opposite signs).
    """
    scale, evidence = _wheel_scale(sample, _mean_wheel_speed(sample), wheel_radius)
    if scale is not None and scale < -WHEEL_SCALE_TOLERANCE and evidence == "the integral of ax" and np.nanmedian(_mean_wheel_speed(sample)) > 0:
        raise InputError(
            f"{shown(sample.source)}: column 'ax' and the wheel speeds' change disagree in sign (factor {scale:.3f} from {evidence}): "
            "a sign-flipped ax (sign = -1 in a column map), or every wheel speed's"
        )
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
    cause, expected = _named_factor(scale, wheel_unit_factors(wheel_radius))
    if abs(scale / expected - 1.0) <= WHEEL_SCALE_TOLERANCE:
        raise InputError(f"{shown(sample.source)}: columns 'omega_*' are {scale:.3f} times the vehicle speed (wheel speed x radius / speed, from {evidence}): {cause}")
    if mode == "strict":
        raise InputError(
            f"{shown(sample.source)}: columns 'omega_*' disagree with the vehicle speed by a factor {scale:.3f} (from {evidence}): "
            "check their unit and the vehicle's wheel_radius"
        )
    direction, radius = ("below", "too small") if scale < 1.0 else ("above", "too large")
    if evidence == "the integral of ax":
        cause = f"wheel_radius {radius} (for wheel speeds in rad/s), an ax offset, or an IMU mounted pitched (gravity in ax: vestim calibrate measures the mounting)"
    else:
        cause = f"wheel_radius {radius}, or the tyres' rolling radius differs from it"
    warnings.warn(
        f"{shown(sample.source)}: wheel speeds x wheel_radius are {abs(scale - 1.0):.1%} {direction} {evidence} (factor {scale:.3f}): {cause}; "
        "going on (--checks strict refuses this)",
        VestimWarning, stacklevel=2,
    )  # fmt: skip


def wheel_unit_factors(wheel_radius: float) -> dict:
    """What makes wheel speeds read ``k`` times their true value (rad/s): cause -> ``k`` (a column map's unit mistakes)."""
    mph, to_rpm = 0.44704, 60.0 / (2.0 * math.pi)
    return {
        'circumferential speeds in m/s given without a unit (unit = "m/s")': wheel_radius,
        'circumferential speeds in km/h given without a unit (unit = "km/h")': 3.6 * wheel_radius,
        'circumferential speeds in mph given without a unit (unit = "mph")': wheel_radius / mph,
        'rpm given without a unit (unit = "rpm")': to_rpm, 'deg/s given without a unit (unit = "deg/s")': 180.0 / math.pi,
        'speeds in m/s declared as km/h (unit = "m/s")': 1.0 / 3.6, 'speeds in km/h declared as m/s (unit = "km/h")': 3.6,
        'speeds in m/s declared as mph (unit = "m/s")': mph, 'speeds in mph declared as m/s (unit = "mph")': 1.0 / mph,
        'speeds in km/h declared as mph (unit = "km/h")': 3.6 * mph, 'speeds in mph declared as km/h (unit = "mph")': 1.0 / (3.6 * mph),
        'rad/s declared as rpm (no unit, or unit = "rad/s")': 1.0 / to_rpm, 'rad/s declared as deg/s (no unit, or unit = "rad/s")': math.pi / 180.0,
    }  # fmt: skip


def _named_factor(factor: float, causes: dict) -> tuple[str, float]:
    """The cause (of ``causes``: cause -> factor) whose factor is nearest ``factor`` (in ratio), and that factor."""
    return min(causes.items(), key=lambda item: abs(math.log(abs(factor) / item[1])) if factor else math.inf)


#: What makes a yaw rate read ``k`` times the wheels' (cause -> k).
_YAW_FACTORS = {
    'a yaw rate in deg/s read as rad/s (unit = "deg/s"), or wheel speeds in rad/s declared deg/s': 180.0 / math.pi,
    'a yaw rate in rad/s declared deg/s (no unit, or unit = "rad/s"), or wheel speeds in deg/s given without a unit': math.pi / 180.0,
}
#: What makes ay read ``k`` times the wheel speed times the yaw rate (cause -> k).
_LATERAL_FACTORS = {'an ay in g read as m/s^2 (unit = "g")': 1.0 / 9.80665, 'an ay in m/s^2 declared g (no unit, or unit = "m/s^2")': 9.80665}


def _centred_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """``(slope, correlation)`` of ``y`` against ``x``, both with their means removed."""
    x, y = x - x.mean(), y - y.mean()
    sxx, syy, sxy = float(np.dot(x, x)), float(np.dot(y, y)), float(np.dot(x, y))
    if sxx <= 0.0 or syy <= 0.0:
        return math.nan, 0.0
    return sxy / sxx, sxy / math.sqrt(sxx * syy)


def check_kinematics(sample: CheckSample, vehicle, mode: str = DEFAULT_CHECKS) -> list[str]:
    """Checks that hold on any drive with wheel speeds, however gentle; the checks that could not conclude, each with why.

    - the yaw rate against the wheels' (an axle's speed difference over its track: of the two
      axles the one that agrees better, :func:`wheels_yaw_rate`), and how late the wheel speeds
      come against the gyro (:data:`LAG_WARNING`);
    - ay against the wheel speed times the yaw rate (its sign and the g / m/s^2 mistakes; a scale is warned about only
      beyond a factor 2: ``ay = dvy/dt + vx r``, and a car that slides after braking on split friction made it 1.6);
    - the steer against the yaw rate (the kinematic ``v delta / L``: its sign, and a gain far too
      small for a road-wheel angle).

    Each fits one signal against the other, both smoothed over :data:`KINEMATIC_SMOOTHING` and
    their means removed (offsets do not matter), over the samples above :data:`MOVING_SPEED`
    where the wheels roll nearly freely (:func:`free_rolling`: slip, split friction and a driver
    countersteering would read as a mistake); it concludes where there are at least
    :data:`KINEMATIC_MIN_SECONDS` of them and the two agree (a correlation of at least
    :data:`KINEMATIC_MIN_CORRELATION` in size).  A sign is refused by name where the correlation
    is :data:`KINEMATIC_REFUSE_CORRELATION` or more in size (warned about below it), a factor that
    is a unit mistake's (:data:`FACTOR_TOLERANCE`) likewise; a scale far off is warned about
    (refused in ``strict``).  The returned lines are the checks that could not conclude.
    """
    source = shown(sample.source)
    t = sample.columns["t"]
    step = float(np.median(np.diff(t))) if t.size > 1 else math.nan
    speed = _mean_wheel_speed(sample) * vehicle.wheel_radius
    acceleration, spread = _rolling_measures(sample)
    usable_base = (speed > MOVING_SPEED) & (acceleration < FREE_ROLLING_AX) & (spread < WHEEL_SPREAD)
    base_seconds = np.count_nonzero(usable_base) * step if math.isfinite(step) else 0.0
    if base_seconds < KINEMATIC_MIN_SECONDS:  # the reason of all three: one line
        return [
            "the kinematic checks (yaw rate against the wheels, ay against speed times yaw rate, steer against yaw rate) could not run: "
            f"{base_seconds:.1f} s of the drive above {MOVING_SPEED:g} m/s with the wheels rolling freely (needs {KINEMATIC_MIN_SECONDS:g} s)"
        ]
    points = max(1, int(round(KINEMATIC_SMOOTHING / step))) if step > 0 else 1
    yaw_rate, ay, steer = (smoothed(sample.columns[name], points) for name in ("yaw_rate", "ay", "steer"))
    wheels = [(smoothed(wheel, points), axle) for wheel, axle in wheels_yaw_rate(sample.columns, vehicle)]
    skipped = []

    def fitted(name, x, y, why):
        usable = np.isfinite(x) & np.isfinite(y) & usable_base
        seconds = np.count_nonzero(usable) * step if math.isfinite(step) else 0.0
        if seconds < KINEMATIC_MIN_SECONDS:
            skipped.append(
                f"the check of {name} could not run: {seconds:.1f} s of the drive above {MOVING_SPEED:g} m/s with the wheels rolling freely "
                f"(needs {KINEMATIC_MIN_SECONDS:g} s)"
            )
            return None
        slope, correlation = _centred_fit(x[usable], y[usable])
        if not abs(correlation) >= KINEMATIC_MIN_CORRELATION:
            skipped.append(f"the check of {name} could not conclude: {why} (correlation {correlation:.2f} over {seconds:.0f} s; needs {KINEMATIC_MIN_CORRELATION:g})")
            return None
        return slope, correlation

    def said(message, refuse):
        if refuse or mode == "strict":
            raise InputError(f"{source}: {message}")
        warnings.warn(f"{source}: {message}; going on (--checks strict refuses this)", VestimWarning, stacklevel=4)

    def judge(found, what, causes, sign_message, tolerance):
        slope, correlation = found
        strong = abs(correlation) >= KINEMATIC_REFUSE_CORRELATION
        if slope < 0.0:
            return said(f"{sign_message} (factor {slope:.3g}, correlation {correlation:.2f})", strong)
        cause, factor = _named_factor(slope, causes)
        if abs(slope / factor - 1.0) <= FACTOR_TOLERANCE:
            return said(f"{what} is {slope:.3g} times what it should be: {cause}", strong)
        if abs(math.log(slope)) > math.log1p(tolerance) and correlation >= KINEMATIC_SCALE_CORRELATION:  # beyond 1 + tolerance either way
            said(f"{what} is {slope:.3g} times what it should be", False)

    def agreement(wheel):  # how well an axle's yaw rate follows the gyro's, in shape
        both = usable_base & np.isfinite(wheel) & np.isfinite(yaw_rate)
        return abs(_centred_fit(wheel[both], yaw_rate[both])[1]) if np.count_nonzero(both) > 2 else 0.0

    wheel_yaw, axle = max(wheels, key=lambda item: agreement(item[0]))
    found = fitted("yaw_rate against the wheels' yaw rate", wheel_yaw, yaw_rate, "the wheels' yaw rate does not follow the gyro's: the car barely turns, the wheels slip, or a signal carries none")
    if found is not None:
        judge(found, f"column 'yaw_rate' against the {axle} wheels' yaw rate (their speed difference over the track)", _YAW_FACTORS,
              f"column 'yaw_rate' turns the other way than the {axle} wheels (their speed difference over the track): a sign-flipped yaw rate "
              "(sign = -1 in a column map), or the left and right wheel speeds swapped", YAW_SCALE_TOLERANCE)  # fmt: skip
        if found[0] > 0.0 and found[1] >= KINEMATIC_SCALE_CORRELATION:
            rolling = usable_base & (acceleration < LAG_FREE_ROLLING_AX)
            late = wheel_speed_lag(t, np.where(rolling, yaw_rate, np.nan), wheels)
            if late is not None and abs(late[0]) > LAG_WARNING:
                warnings.warn(
                    f"{source}: the wheel speeds come {1e3 * late[0]:+.0f} ms after the yaw rate (the {late[1]} wheels' yaw rate against the gyro's): give their "
                    f"delay in the column map (delay = {late[0]:.3f}); vestim calibrate measures it",
                    VestimWarning, stacklevel=3,
                )  # fmt: skip
    found = fitted("ay against the wheel speed times the yaw rate", speed * yaw_rate, ay, "the car barely turns, or ay carries no signal")
    if found is not None:
        judge(found, "column 'ay' against the wheel speed times the yaw rate", _LATERAL_FACTORS,
              "column 'ay' has the opposite sign of the wheel speed times the yaw rate: a sign-flipped ay (sign = -1 in a column map)", 1.0)  # fmt: skip
    found = fitted("steer against the yaw rate", speed * steer / vehicle.wheelbase, yaw_rate, "the car barely steers, or steer carries no signal")
    if found is not None:
        slope, correlation = found
        if slope < 0.0:
            said(f"columns 'steer' and 'yaw_rate' have opposite signs (correlation {correlation:.2f}): one uses another axis convention (sign = -1 in a column map)",
                 abs(correlation) >= KINEMATIC_REFUSE_CORRELATION)  # fmt: skip
        elif slope < STEER_GAIN_LOW:
            said(
                f"column 'steer' is {1 / slope:.0f} times the road-wheel angle the yaw rate implies: it looks like degrees or a "
                "steering-wheel angle (map it in a column map: unit = \"deg\", steering_ratio)", abs(correlation) >= KINEMATIC_REFUSE_CORRELATION,
            )  # fmt: skip
    return skipped


def wheel_speed_lag(t: np.ndarray, gyro: np.ndarray, wheels: list, largest: float = LAG_SEARCH):
    """``(lag [s], axle)``: how late the wheel speeds come against the gyro, or None where no axle's yaw rate follows the gyro's well.

    Of the axles (``wheels``: :func:`wheels_yaw_rate`) whose yaw rate agrees with the gyro's at a
    correlation of :data:`KINEMATIC_SCALE_CORRELATION` or more (at its lag), the smallest lag: a
    delay of the bus is every wheel's, while a driven axle's slip adds a lag of its own (8.6 ms
    on a CommonRoad drive, 60 ms on vestim's wet-road scenario, against 2 ms on the other axle).
    """
    from vestim.io.signals import lag

    found = [(*lag(t, gyro, wheel, largest), axle) for wheel, axle in wheels]
    agreeing = [(delay, axle) for delay, correlation, axle in found if correlation >= KINEMATIC_SCALE_CORRELATION]
    return min(agreeing, key=lambda item: abs(item[0])) if agreeing else None


def wheels_yaw_rate(columns: dict, vehicle) -> list:
    """``[(front, "front"), (rear, "rear")]``: each axle's yaw rate [rad/s] from its wheel speeds, the speed difference over the track (the front's over its cosine of the steer)."""
    radius = vehicle.wheel_radius
    front = (columns["omega_fr"] - columns["omega_fl"]) * radius / (vehicle.track_front * np.cos(columns["steer"]))
    rear = (columns["omega_rr"] - columns["omega_rl"]) * radius / vehicle.track_rear
    return [(front, "front"), (rear, "rear")]


def free_rolling(sample: CheckSample, wheel_radius: float, largest_ax: float | None = None) -> np.ndarray:
    """The samples where the wheels roll nearly freely: the acceleration (of the integral of ax) below ``largest_ax`` (default :data:`FREE_ROLLING_AX`), every wheel within :data:`WHEEL_SPREAD` of the others' median."""
    acceleration, spread = _rolling_measures(sample)
    return (acceleration < (FREE_ROLLING_AX if largest_ax is None else largest_ax)) & (spread < WHEEL_SPREAD)


def _rolling_measures(sample: CheckSample) -> tuple[np.ndarray, np.ndarray]:
    """``(|acceleration| [m/s^2], wheel spread [-])`` of each sample: of the integral of ax; the largest relative distance of a wheel from the four's median."""
    t, integral = sample.columns["t"], sample.columns["ax_integral"]
    acceleration = np.abs(np.gradient(integral, t)) if t.size > 2 else np.zeros(t.size)
    wheels = np.vstack([sample.columns[f"omega_{wheel}"] for wheel in WHEELS])
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        median = np.nanmedian(wheels, axis=0)
        spread = np.nanmax(np.abs(wheels / median - 1.0), axis=0)
    return acceleration, spread


def smoothed(values: np.ndarray, points: int) -> np.ndarray:
    """A moving average over ``points`` samples (NaN where any is missing); the values themselves for one point."""
    values = np.asarray(values, dtype=float)
    if points <= 1 or values.size < points:
        return values
    window = np.ones(points) / points
    return np.convolve(values, window, mode="same")


def check_consistency(log, vehicle, mode: str = DEFAULT_CHECKS) -> None:
    """Refuse logs whose signals disagree in a way only a unit or sign mistake explains (``mode``: :data:`CHECK_MODES`).

    - wheel speeds: see :func:`check_wheel_speed_units`;
    - yaw rate against ``ay / v`` in turns (deg/s reads about 57 times too large), and their signs;
    - steer against the kinematic yaw rate ``v delta / L`` (degrees, or a steering-wheel angle,
      read far too large), and their signs.

    - the kinematic checks of any drive, however gentle (:func:`check_kinematics`): a check that
      cannot conclude says so in one warning, with why.

    ``log`` is a Log or its :class:`CheckSample`.  ``vehicle`` is used for its ``wheel_radius``
    [m], ``wheelbase`` [m] and ``track_rear`` [m] only.  The sign and deg/s checks refuse in ``strict`` and ``warn``
    mode alike; ``off`` checks nothing.
    """
    if check_mode(mode) == "off":
        return
    sample = log if isinstance(log, CheckSample) else CheckSample.of(log)
    check_wheel_speed_units(sample, vehicle.wheel_radius, mode)
    for line in check_kinematics(sample, vehicle, mode):
        warnings.warn(f"{shown(sample.source)}: {line}", VestimWarning, stacklevel=2)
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
