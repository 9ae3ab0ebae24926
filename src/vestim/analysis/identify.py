"""Tyre identification from a drive with a velocity reference: `vestim fit-tyre`.

From the planar equations of the chassis, with the measured lateral acceleration, yaw rate
(its derivative by a Savitzky-Golay filter) and the reference velocities::

    m ay      = F_yf + F_yr                              (eqs 2, 37)
    I_z dr/dt = lf F_yf - lr F_yr                        (eq 3, lateral part)
    alpha_f   = delta - atan((vy + lf r) / vx),   alpha_r = -atan((vy - lr r) / vx)   (eq 26)
    F_y,axle  = F_z,axle(ax) * mu_axle * f_axle(sin(alpha))   (eq 14; axle loads with longitudinal transfer,
                                                           mu_axle the axle's mean road friction / nominal, if logged)

the front and rear lateral Magic Formula curves ``(B, C, D, E)`` are fitted by robust least
squares (scipy ``least_squares``, soft-L1 loss) on both equations at once.  The yaw inertia
and the CG position (lf, with lf + lr fixed) are fitted too; a value the data do not
determine (it ends at its bound) keeps the vehicle file's value, and the report says so.

A drive identifies only what it excites.  Per axle: where its slip angles stay within
:data:`EXCITATION_MIN_SLIP` (a straight drive, a motorway) the curve is the file's, and the
report says so.  Elsewhere the curve is fitted, and the report gives each axle's slip range,
the standard errors of the fitted values (from the fit's Jacobian; the slope ``B C D`` apart,
which a drive in the linear range determines where ``B, C, D, E`` alone are not), the values
that ran to a bound, and whether the fitted peak lies beyond the slip driven (below
:data:`PEAK_REACH` of it): the curve then holds over the range driven, its peak is an
extrapolation.  (Keeping the file's shape where a value ran to its bound was tried: on the
Stanford drive the front's C runs to its lower bound, a curve without a peak over the slips
driven, and the file's shape with a peak inside them made the SMO diverge, 6.0 deg.)
Only samples with ``t < until`` are used, and only the reference vx and vy, never an
estimate.

The effective rolling radius comes from the same samples where the wheels roll freely
(little longitudinal acceleration): the median over samples and wheels of the radius that
makes the measured spin rate match the free-rolling one of the reference vx
(:func:`vestim.physics.free_rolling.free_rolling_wheel_speed`).  It replaces the vehicle
file's ``wheel_radius`` when the two differ by more than :data:`ROLLING_RADIUS_MIN_CHANGE`; the
fitted file then keeps the old radius as ``[wheel_speeds] radius``, the one wheel speeds given as
circumferential speeds are read with (:class:`vestim.physics.params.WheelSpeedSensor`), so the
fitted radius scales those as it scales wheel speeds in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vestim.analysis.fit_quality import AxleIdentification, standard_errors
from vestim.constants import GRAVITY
from vestim.errors import InputError, shown
from vestim.layout import WHEELS
from vestim.physics.free_rolling import free_rolling_wheel_speed
from vestim.physics.mounting import yaw_acceleration as yaw_rate_derivative
from vestim.physics.params import AxleTyres, Vehicle, VehicleFile, WheelSpeedSensor
from vestim.physics.prefilter import NOISY_FACTOR, Prefilter, chosen_prefilter, filtered_noise, sample_rate
from vestim.physics.sensor_noise import SensorNoise, measure_sensor_noise
from vestim.pipeline.sources import prefiltered_log
from vestim.physics.tyre import TyreCurve
from vestim.plots import pyplot, save_figure

#: Savitzky-Golay window [samples] and order for the yaw acceleration.
YAW_ACCELERATION_POINTS = 21
YAW_ACCELERATION_ORDER = 3
#: Every how many samples the fit uses (the signals are smooth at 100 Hz).
FIT_STRIDE = 3
#: Samples below this speed [m/s] are left out (slip angles are ill-defined).
FIT_MIN_SPEED = 5.0
#: Bounds of the fitted values: yaw inertia [kg m^2] as factors of the file's, lf as a fraction of the wheelbase, B, C, D, E.
INERTIA_BOUNDS = (0.3, 3.0)
LF_FRACTION_BOUNDS = (0.3, 0.7)
CURVE_LOWER = (1.0, 0.5, 0.3, -10.0)
CURVE_UPPER = (60.0, 1.99, 2.5, 1.0)
#: Robust loss scale [m/s^2] of the residuals.
LOSS_SCALE = 0.5
#: An axle's slip range (the 95th percentile of |sin(alpha)|) below which the drive does not excite its tyres: the file's curve is kept.
EXCITATION_MIN_SLIP = 0.01
#: The share of the fitted curve's peak slip below which the report calls the peak an extrapolation.
PEAK_REACH = 0.6
#: The percentile of |sin(alpha)| taken as an axle's slip range.
SLIP_RANGE_PERCENTILE = 95.0
#: The curve parameters in the fit's vector: the front curve's B C D E from FRONT_CURVE, the rear's from REAR_CURVE.
FRONT_CURVE, REAR_CURVE = 2, 6
CURVE_NAMES = ("B", "C", "D", "E")
#: Samples where the wheels are taken to roll freely for the rolling radius: |ax| below [m/s^2], vx above [m/s].
FREE_ROLLING_AX, FREE_ROLLING_MIN_SPEED = 0.5, 5.0
#: The fitted rolling radius replaces the file's wheel_radius only when they differ by more than this fraction.
ROLLING_RADIUS_MIN_CHANGE = 0.005
#: Fewest free-rolling samples for a rolling radius.
ROLLING_RADIUS_MIN_SAMPLES = 200


@dataclass(frozen=True)
class TyreFit:
    """The fitted vehicle and how well the curves explain the data."""

    vehicle: Vehicle  # the input vehicle with fitted lateral curves (and Iz, lf where determined)
    determined: dict  # "yaw_inertia", "lf" -> True if fitted, False if the data did not determine it
    rms_lateral: float  # m/s^2, RMS of m ay - (F_yf + F_yr) over m on the fit samples
    rms_yaw: float  # m/s^2, RMS of (I_z dr/dt - lf F_yf + lr F_yr) / (m L)
    samples: int  # samples used
    until: float  # s, fit on t < until
    cornering_stiffness: tuple  # N/rad, front and rear axle: a linear fit F_axle = C alpha on the same samples
    points: dict  # for the figure: slip angles and axle forces per unit load
    rolling_radius: float | None = None  # m, from the wheel speeds (None: too few free-rolling samples)
    rolling_samples: int = 0  # free-rolling samples it came from
    identified: dict | None = None  # "front", "rear" -> AxleIdentification: what the drive identified of that axle's curve
    base_wheel_radius: float | None = None  # m, the vehicle file's (the fitted vehicle's differs if the rolling radius replaced it)
    sensors: SensorNoise | None = None  # the sensors' noise levels measured on the fit part (behind the prefilter)
    prefilter: Prefilter | None = None  # the prefilter the noise called for (None: none, or the vehicle file's own)
    rate: float = math.nan  # Hz, the log's sample rate (the prefilter's design rate)

    def vehicle_file(self, base: VehicleFile) -> VehicleFile:
        """``base`` with the fitted vehicle, and the noise levels and prefilter chosen here where ``base`` gives none.

        Where the prefilter is chosen here and ``base`` has ``[sensors]`` of its own, those are
        scaled by the filter's noise gain: they were the noise in front of it.
        """
        sensors = self.sensors if base.sensors is None else base.sensors
        if base.sensors is not None and self.prefilter is not None:
            sensors = filtered_noise(base.sensors, self.prefilter, self.rate)
        # a fitted rolling radius leaves the radius circumferential wheel speeds are read with as it was: it scales them too
        wheel_speeds = base.wheel_speeds
        if self.vehicle.wheel_radius != base.vehicle.wheel_radius and wheel_speeds is None:
            wheel_speeds = WheelSpeedSensor(radius=base.vehicle.wheel_radius)
        return replace(base, vehicle=self.vehicle, sensors=sensors, prefilter=self.prefilter if base.prefilter is None else base.prefilter, wheel_speeds=wheel_speeds)

    def summary(self) -> str:
        v = self.vehicle
        lines = [f"fitted on {self.samples} samples with t < {self.until:g} s; residual RMS: lateral {self.rms_lateral:.3f} m/s^2, yaw {self.rms_yaw:.3f} m/s^2"]
        for axle, tyres in (("front", v.tyre_front), ("rear", v.tyre_rear)):
            c = tyres.lateral
            lines.append(f"  {axle} lateral: B = {c.B:.4g}, C = {c.C:.4g}, D = {c.D:.4g}, E = {c.E:.4g} (slope {c.slope_at_zero:.3g} per unit load, peak at sin(alpha) = {c.slip_at_peak:.3g})")
            if self.identified is not None:
                lines.append(f"    {self.identified[axle].summary()}")
        lines.append(f"  linear cornering stiffness (for a linear single-track model): front {self.cornering_stiffness[0]:.4g} N/rad, rear {self.cornering_stiffness[1]:.4g} N/rad")
        for name, unit in (("yaw_inertia", "kg m^2"), ("lf", "m")):
            state = "fitted" if self.determined[name] else "not determined by the data (it ran to its bound): kept from the vehicle file"
            lines.append(f"  {name} = {getattr(v, name):.4g} {unit}, {state}")
        if self.rolling_radius is None:
            lines.append(f"  wheel_radius = {v.wheel_radius:.4g} m, kept from the vehicle file (fewer than {ROLLING_RADIUS_MIN_SAMPLES} free-rolling samples)")
        else:
            used = (f"replaces the file's {self.base_wheel_radius:.4g} m" if v.wheel_radius != self.base_wheel_radius
                    else f"within {ROLLING_RADIUS_MIN_CHANGE:.1%} of the file's {v.wheel_radius:.4g} m: kept")  # fmt: skip
            lines.append(f"  rolling radius from the wheel speeds: {self.rolling_radius:.4g} m on {self.rolling_samples} free-rolling samples ({used})")
        if self.prefilter is not None:
            lines.append(
                f"  prefilter: ax, ay, yaw rate low-passed at {self.prefilter.cutoff:g} Hz (their noise is {NOISY_FACTOR:g}x ESP-typical or more); "
                "the noise below is behind it (a vehicle file's own [sensors] are scaled to it too)"
            )
        if self.sensors is not None:
            n = self.sensors
            lines.append(
                f"  sensor noise on the fit part: ax {n.ax:.3g} m/s^2, ay {n.ay:.3g} m/s^2, yaw rate {n.yaw_rate:.3g} rad/s, "
                f"wheel speed {n.wheel_speed:.3g} rad/s, steer {n.steer:.3g} rad"
            )  # fmt: skip
        return "\n".join(lines)


def _fit_samples(log, vehicle: Vehicle, until: float) -> dict:
    """The samples a fit uses (t < until, vx above FIT_MIN_SPEED, every third) and what the fit needs of them."""
    c = log.columns
    t = c["t"]
    yaw_acceleration = yaw_rate_derivative(t, c["yaw_rate"], points=YAW_ACCELERATION_POINTS, order=YAW_ACCELERATION_ORDER)
    usable = (t < until) & (c["vx"] > FIT_MIN_SPEED)
    for name in ("ax", "ay", "yaw_rate", "steer", "vx", "vy"):
        usable &= np.isfinite(c[name])
    usable &= np.isfinite(yaw_acceleration)
    index = np.flatnonzero(usable)[::FIT_STRIDE]
    if index.size < 200:
        raise InputError(f"{shown(log.source)}: only {index.size} usable samples with t < {until:g} s and vx > {FIT_MIN_SPEED:g} m/s (need 200)")
    samples = {name: c[name][index] for name in ("ax", "ay", "yaw_rate", "steer", "vx", "vy")}
    # road friction, if the log has it: each axle's curve scaled by its mean mu / nominal mu
    for axle, wheels in (("front", ("fl", "fr")), ("rear", ("rl", "rr"))):
        if all(f"mu_{w}" in c for w in wheels):
            samples[f"friction_{axle}"] = np.mean([c[f"mu_{w}"][index] for w in wheels], axis=0) / vehicle.nominal_mu
        else:
            samples[f"friction_{axle}"] = 1.0
    samples["yaw_acceleration"] = yaw_acceleration[index]
    samples["count"] = int(index.size)
    return samples


def _axle_forces(parameters, s: dict, vehicle: Vehicle):
    """Axle lateral forces of the parameters ``(Iz, lf, front B C D E, rear B C D E)`` at the samples ``s``."""
    mass, length, height = vehicle.mass, vehicle.wheelbase, vehicle.cg_height
    inertia, lf, *curves = parameters
    lr = length - lf
    front = TyreCurve(*curves[:4])
    rear = TyreCurve(*curves[4:])
    ax, r, steer, vx, vy = s["ax"], s["yaw_rate"], s["steer"], s["vx"], s["vy"]
    alpha_front = steer - np.arctan2(vy + lf * r, vx)
    alpha_rear = -np.arctan2(vy - lr * r, vx)
    load_front = mass * (GRAVITY * lr - ax * height) / length * s["friction_front"]
    load_rear = mass * (GRAVITY * lf + ax * height) / length * s["friction_rear"]
    force_front = load_front * front(np.sin(alpha_front)) * np.cos(steer)
    force_rear = load_rear * rear(np.sin(alpha_rear))
    return inertia, lf, lr, force_front, force_rear, alpha_front, alpha_rear, load_front, load_rear


def _residuals(parameters, s: dict, vehicle: Vehicle) -> np.ndarray:
    """The lateral and yaw equation errors of the parameters, scaled to accelerations."""
    mass, length = vehicle.mass, vehicle.wheelbase
    inertia, lf, lr, force_front, force_rear, *_ = _axle_forces(parameters, s, vehicle)
    return np.concatenate(((mass * s["ay"] - force_front - force_rear) / mass, (inertia * s["yaw_acceleration"] - lf * force_front + lr * force_rear) / (mass * length)))


def _solve(s: dict, vehicle: Vehicle):
    """Robust least squares from the vehicle's curves: the parameters, whether Iz and lf were determined, and each axle's identification.

    The fit of :func:`_fit`; an axle the drive does not excite gets the file's curve back and
    the other is fitted again without it (the module docstring).
    """
    files = [vehicle.yaw_inertia, vehicle.lf, *_curve_values(vehicle.tyre_front.lateral), *_curve_values(vehicle.tyre_rear.lateral)]  # as the fit's vector
    free = [True] * (REAR_CURVE + 4)
    values, determined, fitted_free = _fit(s, vehicle, free, None)
    free[:FRONT_CURVE] = fitted_free[:FRONT_CURVE]  # Iz and lf: fixed if they ran to a bound
    reasons = {}
    for axle, first in (("front", FRONT_CURVE), ("rear", REAR_CURVE)):
        if _slip_range(values, s, vehicle, axle) < EXCITATION_MIN_SLIP:  # not excited: the file's curve
            free[first : first + 4] = [False] * 4
            values[first : first + 4] = files[first : first + 4]
            reasons[axle] = f"the drive does not excite it: below {EXCITATION_MIN_SLIP:g}"
    if not all(free[FRONT_CURVE:]):
        values, refit_determined, _ = _fit(s, vehicle, free, values)
        determined = {name: determined[name] and refit_determined[name] for name in determined}
    errors = standard_errors(lambda vector: _residuals(vector, s, vehicle), values, free, (FRONT_CURVE, REAR_CURVE))
    identified = {}
    for axle, first in (("front", FRONT_CURVE), ("rear", REAR_CURVE)):
        fitted = tuple(name for offset, name in enumerate(CURVE_NAMES) if free[first + offset])
        slip_range = _slip_range(values, s, vehicle, axle)
        if fitted:
            curve = TyreCurve(*values[first : first + 4])
            at_bound = [name for offset, name in enumerate(CURVE_NAMES) if _at_bound(values[first + offset], CURVE_LOWER[offset], CURVE_UPPER[offset])]
            notes = [f"{', '.join(at_bound)} at {'its bound' if len(at_bound) == 1 else 'their bounds'}"] if at_bound else []
            if math.isinf(curve.slip_at_peak):
                notes.append("no peak (C <= 1): the force rises to its asymptote")
            elif slip_range < PEAK_REACH * curve.slip_at_peak:
                notes.append(f"its peak, at {curve.slip_at_peak:.3g}, lies beyond the slip driven: an extrapolation")
            reasons[axle] = "; ".join(notes)
        identified[axle] = AxleIdentification(
            slip_range=slip_range, fitted=fitted, reason=reasons[axle],
            standard_error={**({"B C D": errors[("slope", first)]} if fitted else {}), **{name: errors[first + CURVE_NAMES.index(name)] for name in fitted}},
        )  # fmt: skip
    return values, determined, identified


def _curve_values(curve) -> list:
    return [curve.B, curve.C, curve.D, curve.E]


def _at_bound(value, lower, upper) -> bool:
    return math.isclose(value, lower, rel_tol=1e-3, abs_tol=1e-6) or math.isclose(value, upper, rel_tol=1e-3, abs_tol=1e-6)


def _slip_range(values, s: dict, vehicle: Vehicle, axle: str) -> float:
    """The :data:`SLIP_RANGE_PERCENTILE` percentile of an axle's |sin(alpha)| at the parameters ``values``."""
    *_, alpha_front, alpha_rear, _, _ = _axle_forces(values, s, vehicle)
    return float(np.percentile(np.abs(np.sin(alpha_front if axle == "front" else alpha_rear)), SLIP_RANGE_PERCENTILE))


def _fit(s: dict, vehicle: Vehicle, free: list, fixed):
    """The fit with the values ``free`` marks fitted and the others at ``fixed`` (None: the start); Iz and lf fixed at the file's where they run to a bound."""
    from scipy.optimize import least_squares

    length = vehicle.wheelbase
    start = [vehicle.yaw_inertia, vehicle.lf]
    for axle in (vehicle.tyre_front, vehicle.tyre_rear):
        curve = axle.lateral
        start += [min(max(curve.B, CURVE_LOWER[0]), CURVE_UPPER[0]), min(max(curve.C, 0.9), 1.9), min(max(curve.D, 0.5), 2.0), min(max(curve.E, -5.0), 0.9)]
    lower = [vehicle.yaw_inertia * INERTIA_BOUNDS[0], length * LF_FRACTION_BOUNDS[0], *CURVE_LOWER, *CURVE_LOWER]
    upper = [vehicle.yaw_inertia * INERTIA_BOUNDS[1], length * LF_FRACTION_BOUNDS[1], *CURVE_UPPER, *CURVE_UPPER]
    free = list(free)
    fixed_values = list(start) if fixed is None else list(fixed)
    determined = {"yaw_inertia": True, "lf": True}
    for _ in range(3):  # fit; a geometric value at its bound is not determined: fix it and fit again
        mask = np.array(free)

        def reduced(values, mask=mask, fixed_values=fixed_values):
            full = np.array(fixed_values, dtype=float)
            full[mask] = values
            return _residuals(full, s, vehicle)

        x0 = np.clip(np.array(fixed_values)[mask], np.array(lower)[mask] + 1e-9, np.array(upper)[mask] - 1e-9)
        solution = least_squares(reduced, x0, bounds=(np.array(lower)[mask], np.array(upper)[mask]), loss="soft_l1", f_scale=LOSS_SCALE, x_scale="jac")
        full = np.array(fixed_values, dtype=float)
        full[mask] = solution.x
        at_bound = False
        for position, name in ((0, "yaw_inertia"), (1, "lf")):
            if free[position] and (math.isclose(full[position], lower[position], rel_tol=1e-3) or math.isclose(full[position], upper[position], rel_tol=1e-3)):
                free[position] = False
                determined[name] = False
                full[position] = start[position]
                at_bound = True
        fixed_values = list(full)
        if not at_bound:
            break
    return fixed_values, determined, free


def fit_rolling_radius(log, vehicle: Vehicle, until: float) -> tuple[float | None, int]:
    """The effective rolling radius [m] of the free-rolling samples with ``t < until`` (module docstring), and their count."""
    c = log.columns
    rolling = (c["t"] < until) & (c["vx"] > FREE_ROLLING_MIN_SPEED) & (np.abs(c["ax"]) < FREE_ROLLING_AX)
    for name in ("yaw_rate", "steer"):
        rolling &= np.isfinite(c[name])
    index = np.flatnonzero(rolling)
    ratios = []
    for wheel_index, wheel in enumerate(WHEELS):
        measured = c[f"omega_{wheel}"][index]
        free = free_rolling_wheel_speed(vehicle, wheel_index, c["vx"][index], c["yaw_rate"][index], c["steer"][index])
        usable = np.isfinite(measured) & (measured > 1.0)
        ratios.append(free[usable] / measured[usable])  # radius / file's radius
    ratios = np.concatenate(ratios)
    if ratios.size < ROLLING_RADIUS_MIN_SAMPLES:
        return None, int(ratios.size)
    return float(vehicle.wheel_radius * np.median(ratios)), int(ratios.size)


def fit_tyres(log, vehicle: Vehicle, until: float | None = None, prefilter: Prefilter | None = None) -> TyreFit:
    """Fit the lateral curves (and Iz, lf where determined) on the samples with ``t < until``.

    ``log`` as read, not prefiltered: the sensor noise is measured on its fit part, then the
    fit runs on it through ``prefilter`` (a vehicle file's ``[prefilter]``) or, without one,
    through the prefilter the noise calls for (:func:`vestim.physics.prefilter.chosen_prefilter`:
    none for ESP-typical noise).  The noise levels returned are those behind the prefilter.
    """
    c = log.columns
    if "vx" not in c or "vy" not in c:
        raise InputError(f"{shown(log.source)}: fitting tyres needs a reference 'vx' and 'vy' in the log")
    if vehicle.combined_slip is not None:
        raise InputError(
            f"{shown(log.source)}: fit-tyre fits pure-slip lateral curves, and the base vehicle has [tyre.combined]: "
            "fit with a base vehicle without it, then add the table back"
        )
    until = float(c["t"][-1]) + 1.0 if until is None else float(until)
    measured = measure_sensor_noise({name: values[c["t"] < until] for name, values in c.items()})
    rate = sample_rate(c["t"])
    chosen = chosen_prefilter(measured, rate) if prefilter is None else None
    used = prefilter if prefilter is not None else chosen
    sensors = filtered_noise(measured, used, rate, log.source)
    log = prefiltered_log(log, used)
    c = log.columns
    s = _fit_samples(log, vehicle, until)
    fixed_values, determined, identified = _solve(s, vehicle)
    mass, length = vehicle.mass, vehicle.wheelbase
    ay, rdot = s["ay"], s["yaw_acceleration"]
    inertia, lf, lr, force_front, force_rear, alpha_front, alpha_rear, load_front, load_rear = _axle_forces(fixed_values, s, vehicle)
    fitted = vehicle.replace(
        yaw_inertia=float(inertia),
        lf=float(lf),
        lr=float(lr),
        tyre_front=AxleTyres(longitudinal=vehicle.tyre_front.longitudinal, lateral=TyreCurve(*fixed_values[2:6])),
        tyre_rear=AxleTyres(longitudinal=vehicle.tyre_rear.longitudinal, lateral=TyreCurve(*fixed_values[6:10])),
    )
    rolling_radius, rolling_samples = fit_rolling_radius(log, vehicle, until)
    if rolling_radius is not None and abs(rolling_radius / vehicle.wheel_radius - 1.0) > ROLLING_RADIUS_MIN_CHANGE:
        fitted = fitted.replace(wheel_radius=rolling_radius)
    lateral = (mass * ay - force_front - force_rear) / mass
    yaw = (inertia * rdot - lf * force_front + lr * force_rear) / (mass * length)
    # axle forces from the equations alone (for the figure): solve the two equations for F_yf, F_yr
    measured_front = (lr * mass * ay + inertia * rdot) / length
    measured_rear = (lf * mass * ay - inertia * rdot) / length
    stiffness = (
        float(np.sum(measured_front * alpha_front) / np.sum(alpha_front**2)),
        float(np.sum(measured_rear * alpha_rear) / np.sum(alpha_rear**2)),
    )  # least squares through the origin: the best linear tyre on these samples
    points = {
        "sin_alpha_front": np.sin(alpha_front), "sin_alpha_rear": np.sin(alpha_rear),
        "force_front": measured_front / load_front, "force_rear": measured_rear / load_rear,
    }  # fmt: skip
    return TyreFit(
        sensors=sensors,
        prefilter=chosen,
        rate=rate,
        vehicle=fitted,
        determined=determined,
        rms_lateral=float(np.sqrt(np.mean(lateral**2))),
        rms_yaw=float(np.sqrt(np.mean(yaw**2))),
        samples=s["count"],
        until=until,
        cornering_stiffness=stiffness,
        points=points,
        rolling_radius=rolling_radius,
        rolling_samples=rolling_samples,
        base_wheel_radius=vehicle.wheel_radius,
        identified=identified,
    )


def plot_fit(fit: TyreFit, path) -> None:
    """Axle lateral force per unit load against sin(slip angle), with the fitted curves."""
    from pathlib import Path

    plt = pyplot()
    figure, axes = plt.subplots(1, 2, figsize=(11.0, 4.5), sharey=True)
    for axis, axle, tyres in zip(axes, ("front", "rear"), (fit.vehicle.tyre_front, fit.vehicle.tyre_rear)):
        x = fit.points[f"sin_alpha_{axle}"]
        axis.scatter(x, fit.points[f"force_{axle}"], s=2, alpha=0.25, label="from ay and yaw acceleration")
        grid = np.linspace(min(x.min(), -0.02), max(x.max(), 0.02), 400)
        axis.plot(grid, tyres.lateral(grid), color="tab:red", lw=2, label="fitted Magic Formula")
        axis.set_xlabel(f"sin(slip angle), {axle} axle")
        axis.grid(True, alpha=0.3)
    axes[0].set_ylabel("lateral force / normal load [-]")
    axes[0].legend(loc="best", fontsize=8)
    figure.suptitle(f"Lateral tyre curves fitted on t < {fit.until:g} s ({fit.samples} samples)")
    figure.tight_layout()
    save_figure(figure, Path(path))
