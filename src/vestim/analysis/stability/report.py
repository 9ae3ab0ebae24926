"""The whole analysis of section 3 (:func:`analyse_stability`), its result and its readable report."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from vestim.analysis.stability.envelope import Envelope
from vestim.analysis.stability.friction import FrictionObservability, friction_lines, friction_observability
from vestim.analysis.stability.jacobian_bounds import ConstantsCheck, check_constants, error_constants
from vestim.analysis.stability.lyapunov import simulate_lyapunov
from vestim.analysis.stability.region import REGION_POINTS, certified_region
from vestim.analysis.stability.sylvester import is_negative_definite, k_y_interval, k_y_paper_bound, leading_minors, q_matrix, smallest_k_rr
from vestim.physics.adaptation import DEFAULT_FRICTION, FrictionAdaptation
from vestim.physics.params import ObserverGains, Vehicle

#: Error magnitudes (fractions of the envelope's error bound) along which Q is also checked.
MAGNITUDE_FRACTIONS = tuple(np.linspace(1.0, 0.0, 21))


@dataclass(frozen=True)
class StabilityReport:
    """Result of :func:`analyse_stability`."""

    gains: ObserverGains
    envelope: Envelope
    c: tuple[float, ...]  # c1..c9 (SI: N s/m for c1-c6, 1/s^2 for c7, c8 ... see docs)
    constants_check: ConstantsCheck
    k_x: float  # (m/s^2)/N, eq 51 at the largest force error
    k_y: float  # (m/s^2)/N, eq 52 at the largest force error
    k_rr: float  # 1/s, eq 53 at the yaw-rate error bound
    q: tuple[tuple[float, ...], ...]  # eq 59
    minors: tuple[float, float, float]
    negative_definite: bool
    k_r_min: float | None  # rad/s^2, smallest k_r with Q negative definite (None: no k_r suffices)
    k_vy_interval: tuple[float, float] | None  # m/s^2, the k_vy for which M2 > 0 (eq 62 corrected)
    k_vy_paper_bound: float | None  # m/s^2, eq 62 as printed
    negative_definite_all_magnitudes: bool  # also for every smaller error down to zero
    k_r_min_all_magnitudes: float | None  # rad/s^2, k_r needed for every smaller error too
    tyre_peaks: tuple[float, float] = (math.nan, math.nan)  # slip ratio and sin(alpha) of the front tyre's peaks
    certified_region: dict = field(default_factory=dict)  # where c1 > 0 and c5 > 0 pointwise
    lyapunov_check: dict = field(default_factory=dict)  # simulated V, see simulate_lyapunov
    friction: FrictionObservability | None = None  # where the online friction estimate is observable, its bias from a vy error

    def to_json(self) -> dict:
        """The JSON document ``vestim stability --json`` writes."""
        return {
            "c": list(self.c),
            "minors": list(self.minors),
            "negative_definite": self.negative_definite,
            "k_r_min": self.k_r_min,
            "gains": {"k_vx": self.gains.k_vx, "k_vy": self.gains.k_vy, "k_r": self.gains.k_r},
            "eta": {"force": self.gains.eta_force, "yaw": self.gains.eta_yaw},
            "evaluated_at": {
                "error": {"vx": self.envelope.error_vx, "vy": self.envelope.error_vy, "yaw_rate": self.envelope.error_yaw_rate},
                "largest_force_error": {"x": self.constants_check.largest_force_error[0], "y": self.constants_check.largest_force_error[1]},
                "k_x": self.k_x,
                "k_y": self.k_y,
                "k_rr": self.k_rr,
            },
            "q": [list(row) for row in self.q],
            "k_vy_interval": None if self.k_vy_interval is None else list(self.k_vy_interval),
            "k_vy_paper_eq62": self.k_vy_paper_bound,
            "negative_definite_all_magnitudes": self.negative_definite_all_magnitudes,
            "k_r_min_all_magnitudes": self.k_r_min_all_magnitudes,
            "tyre_peaks": {"slip_ratio": self.tyre_peaks[0], "sin_slip_angle": self.tyre_peaks[1]},
            "constants_check": asdict(self.constants_check),
            "envelope": asdict(self.envelope),
            "certified_region": self.certified_region,
            "lyapunov_check": self.lyapunov_check,
            "friction": None if self.friction is None else asdict(self.friction),
        }


def analyse_stability(
    vehicle: Vehicle, gains: ObserverGains, envelope: Envelope | None = None, trials: int = 200, region: bool = True, friction: FrictionAdaptation | None = None
) -> StabilityReport:  # fmt: skip
    """Section 3 of the paper, computed for ``vehicle`` and ``gains`` over ``envelope``; ``friction``: the settings of the friction estimate analysed."""
    envelope = Envelope() if envelope is None else envelope
    c = error_constants(vehicle, envelope)
    check = check_constants(vehicle, envelope, c)
    force_y = check.largest_force_error[1]
    yaw_error = envelope.error_yaw_rate
    largest_error = (*check.largest_force_error, yaw_error)
    k_x, k_y, k_rr = _effective_gains(gains, largest_error, 1.0)
    q = q_matrix(c, k_x, k_y, k_rr)
    minors = leading_minors(q)
    k_rr_min = smallest_k_rr(q, c[8])
    k_r_min = None if k_rr_min is None else max(k_rr_min, 0.0) * (yaw_error + gains.eta_yaw)
    interval = k_y_interval(c, k_x)
    k_vy_interval = None if interval is None else tuple(float(v * (force_y + gains.eta_force)) for v in interval)
    paper = k_y_paper_bound(c, k_x)
    all_negative, k_r_min_all = _all_magnitudes(c, gains, largest_error)
    return StabilityReport(
        gains=gains,
        envelope=envelope,
        c=tuple(float(v) for v in c),
        constants_check=check,
        k_x=float(k_x),
        k_y=float(k_y),
        k_rr=float(k_rr),
        q=tuple(tuple(float(v) for v in row) for row in q),
        minors=minors,
        negative_definite=is_negative_definite(minors),
        k_r_min=None if k_r_min is None else float(k_r_min),
        k_vy_interval=k_vy_interval,
        k_vy_paper_bound=None if paper is None else float(paper * (force_y + gains.eta_force)),
        negative_definite_all_magnitudes=bool(all_negative),
        k_r_min_all_magnitudes=None if k_r_min_all is None else float(k_r_min_all),
        tyre_peaks=(vehicle.tyre_front.longitudinal.slip_at_peak, vehicle.tyre_front.lateral.slip_at_peak),
        certified_region=certified_region(vehicle, envelope) if region else {},
        lyapunov_check=simulate_lyapunov(vehicle, gains, envelope, trials) if trials else {},
        friction=friction_observability(vehicle, envelope, DEFAULT_FRICTION if friction is None else friction),
    )


def _effective_gains(gains: ObserverGains, largest_error: tuple[float, float, float], fraction: float) -> tuple[float, float, float]:
    """``k_x, k_y, k_rr`` of eqs 51-53 at ``fraction`` of the largest errors ``(|dFx| [N], |dFy| [N], |r~| [rad/s])``."""
    force_x, force_y, yaw_error = largest_error
    k_x = gains.k_vx / (fraction * force_x + gains.eta_force)  # eq 51
    k_y = gains.k_vy / (fraction * force_y + gains.eta_force)  # eq 52
    k_rr = gains.k_r / (fraction * yaw_error + gains.eta_yaw)  # eq 53
    return k_x, k_y, k_rr


def _all_magnitudes(c: np.ndarray, gains: ObserverGains, largest_error: tuple[float, float, float]) -> tuple[bool, float | None]:
    """Is Q negative definite at every fraction of ``MAGNITUDE_FRACTIONS``, and the k_r all of them need (None: none does)."""
    yaw_error = largest_error[2]
    all_negative = True
    k_r_min_all = 0.0
    for fraction in MAGNITUDE_FRACTIONS:
        q_f = q_matrix(c, *_effective_gains(gains, largest_error, fraction))
        all_negative &= is_negative_definite(leading_minors(q_f))
        needed = smallest_k_rr(q_f, c[8])
        if needed is None or k_r_min_all is None:
            k_r_min_all = None
        else:
            k_r_min_all = max(k_r_min_all, max(needed, 0.0) * (fraction * yaw_error + gains.eta_yaw))
    return all_negative, k_r_min_all


def report_text(report: StabilityReport) -> str:
    """A readable report of a :class:`StabilityReport`."""
    e = report.envelope
    g = report.gains
    c = report.c
    lines = [
        f"gains: k_vx = {g.k_vx:g} m/s^2, k_vy = {g.k_vy:g} m/s^2, k_r = {g.k_r:g} rad/s^2, eta_force = {g.eta_force:g} N, eta_yaw = {g.eta_yaw:g} rad/s",
        f"envelope: speed {e.speed[0]:g}..{e.speed[1]:g} m/s, slip ratio {e.slip_ratio[0]:g}..{e.slip_ratio[1]:g}, "
        f"slip angle {e.slip_angle[0]:g}..{e.slip_angle[1]:g} rad, steer {e.steer[0]:g}..{e.steer[1]:g} rad, mu {e.mu[0]:g}..{e.mu[1]:g}; "
        f"errors up to vx {e.error_vx:g} m/s, vy {e.error_vy:g} m/s, r {e.error_yaw_rate:g} rad/s; {e.points} points",
        "constants (eqs 55-57):",
        f"  c1 = {c[0]:.5g}  c2 = {c[1]:.5g}  c3 = {c[2]:.5g}   [N s/m, N s/m, N s]",
        f"  c4 = {c[3]:.5g}  c5 = {c[4]:.5g}  c6 = {c[5]:.5g}   [N s/m, N s/m, N s]",
        f"  c7 = {c[6]:.5g}  c8 = {c[7]:.5g}  c9 = {c[8]:.5g}   [1/(m s), 1/(m s), 1/s]",
        f"  check on {report.constants_check.pairs} fresh pairs: eq 55 holds for {100 * report.constants_check.holds[0]:.2f}%, "
        f"eq 56 {100 * report.constants_check.holds[1]:.2f}%, eq 57 {100 * report.constants_check.holds[2]:.2f}%",
        f"effective gains at the largest error (|dFx| = {report.constants_check.largest_force_error[0]:.4g} N, "
        f"|dFy| = {report.constants_check.largest_force_error[1]:.4g} N, |r~| = {e.error_yaw_rate:g} rad/s): "
        f"k_x = {report.k_x:.4g}, k_y = {report.k_y:.4g}, k_rr = {report.k_rr:.4g}",
        "Q (eq 59):",
        *[f"  [{'  '.join(f'{v:11.4g}' for v in row)} ]" for row in report.q],
        f"leading minors: M1 = {report.minors[0]:.4g}, M2 = {report.minors[1]:.4g}, M3 = det(Q) = {report.minors[2]:.4g} "
        "(negative definite iff M1 < 0, M2 > 0, M3 < 0)",
        f"verdict: Q is {'NEGATIVE DEFINITE' if report.negative_definite else 'NOT negative definite'} at the largest error; "
        f"negative definite for every smaller error down to zero too: {'yes' if report.negative_definite_all_magnitudes else 'no'}",
        _k_r_min_line(report),
        _eq_62_line(report),
    ]
    if report.certified_region:
        lines.append(_region_line(report))
    if report.lyapunov_check:
        lines.append(_simulation_line(report.lyapunov_check))
    if report.friction is not None:
        lines.extend(friction_lines(report.friction))
    return "\n".join(lines)


def _k_r_min_line(report: StabilityReport) -> str:
    """The report's line on k_r_min, or why there is none."""
    if report.k_r_min is not None:
        text = f"{report.k_r_min:.4g} rad/s^2 at the largest error"
    elif min(report.c[0], report.c[4]) <= 0:
        text = "none: c1 or c5 <= 0, the envelope reaches beyond the tyre peak and no gains give the guarantee"
    else:
        text = "none: M1 < 0 < M2 fails, no k_r suffices (change k_vx, k_vy, see eq 62)"
    if report.k_r_min_all_magnitudes is not None:
        text += f", {report.k_r_min_all_magnitudes:.4g} rad/s^2 for every error size"
    return "k_r_min: " + text


def _eq_62_line(report: StabilityReport) -> str:
    """The report's line on the k_vy of eq 62, corrected and as printed."""
    interval = report.k_vy_interval
    text = "no k_vy" if interval is None else f"{interval[0]:.4g} < k_vy < {interval[1]:.4g} m/s^2"
    if report.k_vy_paper_bound is not None:
        text += f"; as printed in the paper: k_vy > {report.k_vy_paper_bound:.4g} m/s^2"
    return "eq 62 (corrected, M2 > 0): " + text


def _interval(values) -> str:
    """A ``[low, high]`` interval of the certified region as text, or "none"."""
    return "none" if values is None else f"[{values[0]:.3g}, {values[1]:.3g}]"


def _region_line(report: StabilityReport) -> str:
    """The report's line on the certified region (:func:`~vestim.analysis.stability.region.certified_region`)."""
    region = report.certified_region
    return (
        f"certified region at {region['at_speed']:.3g} m/s straight ahead (grid {REGION_POINTS} points): c1 > 0 for slip ratio in "
        f"{_interval(region['c1_positive_slip_ratio'])}, c5 > 0 for slip angle in {_interval(region['c5_positive_slip_angle'])} rad "
        f"(the tyre peaks at slip {report.tyre_peaks[0]:.3g} and sin(alpha) {report.tyre_peaks[1]:.3g})"
    )


def _simulation_line(check: dict) -> str:
    """The report's line on the simulated V (:func:`~vestim.analysis.stability.lyapunov.simulate_lyapunov`)."""
    return (
        f"simulation: V decreased in {check['decreasing']} of {check['trials']} trials ({100 * check['fraction_decreasing']:.1f}%), "
        f"fell below 1% of V(0) within {check['horizon_s']:g} s in {100 * check['fraction_below_1_percent_at_end']:.1f}%; "
        f"{check['trials_leaving_envelope']} trials left the envelope (speed, slip or sideslip); "
        + ("" if check["fraction_decreasing_inside_envelope"] is None else f"of those that stayed in it, V decreased in {100 * check['fraction_decreasing_inside_envelope']:.1f}%")
    )
