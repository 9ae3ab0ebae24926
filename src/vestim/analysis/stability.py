"""The paper's section 3, computed: error bounds c1..c9, the matrix Q, its minors, k_r_min.

Method (see ``docs/stability.md``):

1. **Operating points.** Random points of an :class:`Envelope`: speed, steer, the slip
   angles of the front and rear axle (mapped to ``vy, r`` with the small-angle relations
   ``alpha_f = delta - (vy + r lf)/vx``, ``alpha_r = -(vy - r lr)/vx``), a slip ratio and a
   road friction per wheel (wheel speeds follow), and the CG accelerations the plant has
   there (so the loads are consistent).
2. **Constants (eqs 55-57).** With ``x~ = x - x_hat`` the force error is, by the mean-value
   theorem, ``F(x) - F(x - x~) = J x~`` with the Jacobian ``J = dF/d(vx, vy, r)`` of the
   observer's force model taken somewhere on the segment between ``x`` and ``x_hat``.  So
   the tightest constants are bounds of the Jacobian entries over the envelope widened by
   the error box: ``c1 = min(-dFx/dvx)``, ``c2 = max|dFx/dvy|``, ``c3 = max|dFx/dr|``,
   ``c4 = max|dFy/dvx|``, ``c5 = min(-dFy/dvy)``, ``c6 = max|dFy/dr|``,
   ``c7 = max|dMz/dvx|/Iz``, ``c8 = max|dMz/dvy|/Iz``, ``c9 = max(dMz/dr)/Iz`` (which may
   be negative: yaw damping).  Jacobians by central differences of the one model.
3. **Validation.** On independent random pairs ``(x, x~)`` the exact force errors are
   checked against eqs 55-57 with those constants; the fraction that holds is reported.
4. **Q (eq 59).** ``k_x = k_vx/(|dFx| + eta)``, ``k_y = k_vy/(|dFy| + eta)`` and
   ``k_rr = k_r/(|r~| + eta_yaw)`` (eqs 51-53) are evaluated at the largest error of the
   envelope: ``|dFx|, |dFy|`` the largest force errors seen on the validation pairs,
   ``|r~|`` the yaw-rate error bound.  Those are the smallest effective slopes; as the
   error shrinks they grow towards ``k / eta``, and the verdict is also checked along that
   way (``negative_definite_all_magnitudes``).
5. **Sylvester.** Q is negative definite iff its leading principal minors alternate,
   ``M1 < 0, M2 > 0, M3 < 0`` (the paper says "all negative", erratum 10).  ``M3`` is affine in
   ``Q33 = c9 - k_rr``, which gives the smallest ``k_r`` in closed form when ``M1 < 0 < M2``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from vestim.errors import InputError
from vestim.estimators.base import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
from vestim.estimators.smo import estimated_forces
from vestim.physics.model import (
    LOAD_STATIC,
    LOW_SPEED,
    WHEEL_X,
    WHEEL_Y,
    consistent_accelerations,
    kernel_parameters,
    unit_forces,
    unit_scratch,
)
from vestim.physics.params import ObserverGains, Vehicle
from vestim.checks import read_toml

#: Central-difference steps of the Jacobian: m/s for vx, vy; rad/s for r.
JACOBIAN_STEP_VELOCITY = 1e-5
JACOBIAN_STEP_YAW_RATE = 1e-6
#: Error magnitudes (fractions of the envelope's error bound) along which Q is also checked.
MAGNITUDE_FRACTIONS = tuple(np.linspace(1.0, 0.0, 21))


@dataclass(frozen=True)
class Envelope:
    """Operating envelope and largest estimation error of a stability analysis (SI units)."""

    speed: tuple[float, float] = (10.0, 40.0)  # m/s, vx
    slip_ratio: tuple[float, float] = (-0.1, 0.1)  # -, each wheel
    slip_angle: tuple[float, float] = (-0.08, 0.08)  # rad, front and rear axle
    steer: tuple[float, float] = (-0.05, 0.05)  # rad, front road-wheel angle
    mu: tuple[float, float] = (0.5, 1.0)  # -, each wheel
    error_vx: float = 0.5  # m/s, largest |vx - vx_hat|
    error_vy: float = 0.3  # m/s, largest |vy - vy_hat|
    error_yaw_rate: float = 0.1  # rad/s, largest |r - r_hat|
    points: int = 4000  # operating points sampled for the constants
    seed: int = 1  # seed of every random draw

    def __post_init__(self):
        def check_range(name, low_limit=-math.inf, high_limit=math.inf):
            value = getattr(self, name)
            try:
                low, high = (float(v) for v in value)
            except (TypeError, ValueError):
                raise InputError(f"envelope.{name} must be two numbers [low, high], got {value!r}") from None
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise InputError(f"envelope.{name} must be [low, high] with low <= high, got {value!r}")
            if low < low_limit or high > high_limit:
                raise InputError(f"envelope.{name} must lie within [{low_limit:g}, {high_limit:g}], got {value!r}")
            object.__setattr__(self, name, (low, high))

        check_range("speed", 2.0 * LOW_SPEED, 100.0)
        check_range("slip_ratio", -0.9, 2.0)
        check_range("slip_angle", -1.0, 1.0)
        check_range("steer", -0.7, 0.7)
        check_range("mu", 0.05, 2.0)
        for name in ("error_vx", "error_vy", "error_yaw_rate"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise InputError(f"error.{name.removeprefix('error_')} must be a positive number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.error_vx >= self.speed[0] - LOW_SPEED:
            raise InputError(f"error.vx = {self.error_vx} m/s must be below the lowest speed {self.speed[0]} m/s")
        for name in ("points", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < (10 if name == "points" else 0):
                raise InputError(f"sampling.{name} must be an integer >= {10 if name == 'points' else 0}, got {value!r}")


_ENVELOPE_KEYS = {"speed", "slip_ratio", "slip_angle", "steer", "mu"}
_ERROR_KEYS = {"vx", "vy", "yaw_rate"}
_SAMPLING_KEYS = {"points", "seed"}


def load_envelope(path: str | Path) -> Envelope:
    """Read an envelope file (TOML, tables ``[envelope]``, ``[error]``, ``[sampling]``, all optional)."""
    path = Path(path)
    data = read_toml(path, "envelope file")
    values = {}
    for table, keys, prefix in (("envelope", _ENVELOPE_KEYS, ""), ("error", _ERROR_KEYS, "error_"), ("sampling", _SAMPLING_KEYS, "")):
        content = data.pop(table, {})
        if not isinstance(content, dict):
            raise InputError(f"{path}: '{table}' must be a table")
        unknown = sorted(set(content) - keys)
        if unknown:
            raise InputError(f"{path}: unknown key '{table}.{unknown[0]}'")
        values.update({prefix + key: value for key, value in content.items()})
    if data:
        raise InputError(f"{path}: unknown table or key '{sorted(data)[0]}'")
    try:
        return Envelope(**values)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None


def operating_points(vehicle: Vehicle, speed, steer, alpha_front, alpha_rear, slip, mu):
    """Truth states ``(n, 3)`` and measurement rows ``(n, MEASUREMENT_SIZE)`` from envelope coordinates.

    ``speed, steer, alpha_front, alpha_rear`` are arrays (n,) [m/s, rad, rad, rad];
    ``slip`` and ``mu`` arrays (n, 4).  Wheel speeds follow from the slips, the CG
    accelerations from the plant's forces there.
    """
    params = kernel_parameters(vehicle)
    front_lateral = (steer - alpha_front) * speed  # vy + r lf
    rear_lateral = -alpha_rear * speed  # vy - r lr
    yaw_rate = (front_lateral - rear_lateral) / vehicle.wheelbase
    vy = rear_lateral + yaw_rate * vehicle.lr
    count = speed.shape[0]
    states = np.ascontiguousarray(np.column_stack((speed, vy, yaw_rate)))
    rows = np.zeros((count, MEASUREMENT_SIZE))
    rows[:, M_YAW_RATE] = yaw_rate
    rows[:, M_STEER] = steer
    rows[:, M_MU : M_MU + 4] = mu
    x = params.vehicle[WHEEL_X : WHEEL_X + 4]
    y = params.vehicle[WHEEL_Y : WHEEL_Y + 4]
    for wheel in range(4):
        v_body_x = speed - yaw_rate * y[wheel]
        v_body_y = vy + yaw_rate * x[wheel]
        wheel_steer = steer if wheel < 2 else 0.0
        v_wheel_x = v_body_x * np.cos(wheel_steer) + v_body_y * np.sin(wheel_steer)
        rows[:, M_OMEGA + wheel] = (1.0 + slip[:, wheel]) * v_wheel_x / vehicle.wheel_radius
    _fill_accelerations(params.vehicle, params.tyre, states, rows)
    return states, rows


def sample_operating_points(vehicle: Vehicle, envelope: Envelope, count: int, rng: np.random.Generator):
    """Random truth states and measurement rows inside the envelope (see :func:`operating_points`)."""
    return operating_points(
        vehicle,
        speed=rng.uniform(*envelope.speed, count),
        steer=rng.uniform(*envelope.steer, count),
        alpha_front=rng.uniform(*envelope.slip_angle, count),
        alpha_rear=rng.uniform(*envelope.slip_angle, count),
        slip=rng.uniform(*envelope.slip_ratio, (count, 4)),
        mu=rng.uniform(*envelope.mu, (count, 4)),
    )


@njit(cache=True, error_model="numpy")
def _fill_accelerations(vehicle, tyre, states, rows):
    """The CG accelerations the plant has at each truth state (loads consistent with forces)."""
    unit = unit_scratch()
    for k in range(states.shape[0]):
        row = rows[k]
        unit_forces(vehicle, tyre, states[k, 0], states[k, 1], states[k, 2], row[M_OMEGA : M_OMEGA + 4], row[M_STEER], row[M_MU : M_MU + 4], unit)
        ax, ay = consistent_accelerations(vehicle, unit)
        row[M_AX] = ax
        row[M_AY] = ay


@njit(cache=True, error_model="numpy")
def _force_jacobians(vehicle, tyre, points, rows, out):
    """Central-difference Jacobians of ``(Fx, Fy, Mz)`` w.r.t. ``(vx, vy, r)`` into ``out`` (n, 3, 3)."""
    unit = unit_scratch()
    shifted = np.empty(3)
    steps = (JACOBIAN_STEP_VELOCITY, JACOBIAN_STEP_VELOCITY, JACOBIAN_STEP_YAW_RATE)
    for k in range(points.shape[0]):
        for column in range(3):
            for i in range(3):
                shifted[i] = points[k, i]
            shifted[column] = points[k, column] + steps[column]
            plus = estimated_forces(vehicle, tyre, shifted, rows[k], unit)
            shifted[column] = points[k, column] - steps[column]
            minus = estimated_forces(vehicle, tyre, shifted, rows[k], unit)
            for i in range(3):
                out[k, i, column] = (plus[i] - minus[i]) / (2.0 * steps[column])


@njit(cache=True, error_model="numpy")
def _force_errors(vehicle, tyre, truth, estimates, rows, out):
    """Exact ``F(x) - F(x_hat)`` for each pair into ``out`` (n, 3)."""
    unit = unit_scratch()
    for k in range(truth.shape[0]):
        exact = estimated_forces(vehicle, tyre, truth[k], rows[k], unit)
        estimated = estimated_forces(vehicle, tyre, estimates[k], rows[k], unit)
        for i in range(3):
            out[k, i] = exact[i] - estimated[i]


def _error_box(envelope: Envelope, count: int, rng: np.random.Generator) -> np.ndarray:
    bounds = np.array([envelope.error_vx, envelope.error_vy, envelope.error_yaw_rate])
    return rng.uniform(-1.0, 1.0, (count, 3)) * bounds


def error_constants(vehicle: Vehicle, envelope: Envelope) -> np.ndarray:
    """The tightest c1..c9 of eqs 55-57 over the sampled envelope widened by the error box."""
    rng = np.random.default_rng(envelope.seed)
    states, rows = sample_operating_points(vehicle, envelope, envelope.points, rng)
    points = states + _error_box(envelope, envelope.points, rng)  # where the mean-value Jacobian may sit
    points = np.vstack((states, points))
    rows = np.vstack((rows, rows))
    params = kernel_parameters(vehicle)
    jacobians = np.empty((points.shape[0], 3, 3))
    _force_jacobians(params.vehicle, params.tyre, points, rows, jacobians)
    inertia = vehicle.yaw_inertia
    return np.array(
        [
            np.min(-jacobians[:, 0, 0]),
            np.max(np.abs(jacobians[:, 0, 1])),
            np.max(np.abs(jacobians[:, 0, 2])),
            np.max(np.abs(jacobians[:, 1, 0])),
            np.min(-jacobians[:, 1, 1]),
            np.max(np.abs(jacobians[:, 1, 2])),
            np.max(np.abs(jacobians[:, 2, 0])) / inertia,
            np.max(np.abs(jacobians[:, 2, 1])) / inertia,
            np.max(jacobians[:, 2, 2]) / inertia,
        ]
    )


@dataclass(frozen=True)
class ConstantsCheck:
    """Independent check of eqs 55-57 on random (state, error) pairs."""

    pairs: int  # pairs tried
    holds: tuple[float, float, float]  # fraction of pairs satisfying eq 55, 56, 57
    largest_force_error: tuple[float, float]  # N, max |Fx - Fx_hat|, max |Fy - Fy_hat| seen


def check_constants(vehicle: Vehicle, envelope: Envelope, constants: np.ndarray, pairs: int = 20000) -> ConstantsCheck:
    """Check eqs 55-57 with ``constants`` on ``pairs`` fresh random pairs (exact force errors)."""
    rng = np.random.default_rng(envelope.seed + 1)
    states, rows = sample_operating_points(vehicle, envelope, pairs, rng)
    errors = _error_box(envelope, pairs, rng)
    params = kernel_parameters(vehicle)
    force_errors = np.empty((pairs, 3))
    _force_errors(params.vehicle, params.tyre, states, states - errors, rows, force_errors)
    c = constants
    ex, ey, er = np.abs(errors[:, 0]), np.abs(errors[:, 1]), np.abs(errors[:, 2])
    slack = 1e-9 * (1.0 + np.abs(force_errors) * np.abs(errors)).max(axis=1)
    holds_55 = force_errors[:, 0] * errors[:, 0] <= -c[0] * ex**2 + c[1] * ex * ey + c[2] * ex * er + slack
    holds_56 = force_errors[:, 1] * errors[:, 1] <= c[3] * ey * ex - c[4] * ey**2 + c[5] * ey * er + slack
    holds_57 = errors[:, 2] * force_errors[:, 2] / vehicle.yaw_inertia <= c[6] * ex * er + c[7] * ey * er + c[8] * er**2 + slack
    return ConstantsCheck(
        pairs=pairs,
        holds=(float(holds_55.mean()), float(holds_56.mean()), float(holds_57.mean())),
        largest_force_error=(float(np.abs(force_errors[:, 0]).max()), float(np.abs(force_errors[:, 1]).max())),
    )


def q_matrix(c: np.ndarray, k_x: float, k_y: float, k_rr: float) -> np.ndarray:
    """Q of eq 59."""
    return np.array(
        [
            [-k_x * c[0], 0.5 * (k_x * c[1] + k_y * c[3]), 0.5 * (k_x * c[2] + c[6])],
            [0.5 * (k_x * c[1] + k_y * c[3]), -k_y * c[4], 0.5 * (k_y * c[5] + c[7])],
            [0.5 * (k_x * c[2] + c[6]), 0.5 * (k_y * c[5] + c[7]), c[8] - k_rr],
        ]
    )


def leading_minors(q: np.ndarray) -> tuple[float, float, float]:
    """Leading principal minors of a 3x3 matrix."""
    return (float(q[0, 0]), float(q[0, 0] * q[1, 1] - q[0, 1] * q[1, 0]), float(np.linalg.det(q)))


def is_negative_definite(minors) -> bool:
    """Sylvester's criterion for negative definiteness: M1 < 0, M2 > 0, M3 < 0."""
    return minors[0] < 0.0 and minors[1] > 0.0 and minors[2] < 0.0


def smallest_k_rr(q: np.ndarray, c9: float) -> float | None:
    """Smallest ``k_rr`` making Q negative definite; None if ``M1 < 0 < M2`` fails (no k_r helps).

    ``det(Q) = Q33 M2 + det(Q with Q33 = 0)`` (cofactor expansion) is affine in
    ``Q33 = c9 - k_rr``, so ``det(Q) < 0`` iff ``k_rr > c9 + det(Q with Q33 = 0) / M2``.
    """
    minor_1, minor_2, _ = leading_minors(q)
    if not (minor_1 < 0.0 and minor_2 > 0.0):
        return None
    without = q.copy()
    without[2, 2] = 0.0
    return float(c9 + np.linalg.det(without) / minor_2)


def k_y_interval(c: np.ndarray, k_x: float) -> tuple[float, float] | None:
    """The ``k_y`` with ``M2 > 0`` (eq 60 solved correctly), or None if there is none.

    ``M2 = k_x c1 k_y c5 - (k_x c2 + k_y c4)^2 / 4 > 0`` holds between the roots
    ``k_x / c4^2 * ((2 c1 c5 - c2 c4) -/+ 2 sqrt(c1 c5 (c1 c5 - c2 c4)))``.
    """
    c1, c2, c4, c5 = c[0], c[1], c[3], c[4]
    if c1 <= 0.0 or c5 <= 0.0:
        return None
    if c4 == 0.0:
        return (k_x * c2**2 / (4.0 * c1 * c5), math.inf)
    discriminant = c1 * c5 * (c1 * c5 - c2 * c4)
    if discriminant <= 0.0:
        return None
    centre = 2.0 * c1 * c5 - c2 * c4
    half_width = 2.0 * math.sqrt(discriminant)
    return (k_x * (centre - half_width) / c4**2, k_x * (centre + half_width) / c4**2)


def k_y_paper_bound(c: np.ndarray, k_x: float) -> float | None:
    """Eq 62 exactly as printed (it asks for M2 < 0 and has a sign typo; kept for comparison)."""
    c1, c2, c4, c5 = c[0], c[1], c[3], c[4]
    if c4 == 0.0:
        return None
    inside = ((c2 * c4 + 2.0 * c1 * c5) / c4) ** 2 - c2**2
    if inside < 0.0:
        return None
    return float(k_x / c4 * (math.sqrt(inside) - (c2 * c4 - 2.0 * c1 * c5) / c4))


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
        }


# --- where the guarantee holds -------------------------------------------------------------

#: Grid of the certified-region maps: slip ratio, slip angle [rad], points per axis.
REGION_SLIP_RATIO = (-0.5, 0.5)
REGION_SLIP_ANGLE = (-0.45, 0.45)
REGION_POINTS = 121
REGION_SPEEDS = 40


def certified_region(vehicle: Vehicle, envelope: Envelope) -> dict:
    """Pointwise ``c1 = -dFx/dvx`` over slip ratio x speed and ``c5 = -dFy/dvy`` over slip angle x speed.

    Straight-ahead points (no steer, mu = the vehicle's nominal friction); all four wheels at the
    same slip ratio for the first map, both axles at the same slip angle for the second.
    """
    params = kernel_parameters(vehicle)
    speeds = np.linspace(max(2.0 * LOW_SPEED, 0.5 * envelope.speed[0]), 1.25 * envelope.speed[1], REGION_SPEEDS)
    slips = np.linspace(*REGION_SLIP_RATIO, REGION_POINTS)
    angles = np.linspace(*REGION_SLIP_ANGLE, REGION_POINTS)
    maps = {}
    for name, axis in (("c1", slips), ("c5", angles)):
        speed, coordinate = (grid.ravel() for grid in np.meshgrid(speeds, axis, indexing="ij"))
        zero = np.zeros_like(speed)
        count = speed.size
        if name == "c1":
            slip = np.repeat(coordinate[:, None], 4, axis=1)
            states, rows = operating_points(vehicle, speed, zero, zero, zero, slip, np.full((count, 4), vehicle.nominal_mu))
        else:
            states, rows = operating_points(vehicle, speed, zero, coordinate, coordinate, np.zeros((count, 4)), np.full((count, 4), vehicle.nominal_mu))
        jacobians = np.empty((count, 3, 3))
        _force_jacobians(params.vehicle, params.tyre, states, rows, jacobians)
        index = 0 if name == "c1" else 1
        maps[name] = (-jacobians[:, index, index]).reshape(speeds.size, axis.size)
    mid = speeds.size // 2

    def positive_interval(values, axis):
        positive = values[mid] > 0.0
        if not positive[axis.size // 2]:
            return None
        left = right = axis.size // 2
        while left > 0 and positive[left - 1]:
            left -= 1
        while right < axis.size - 1 and positive[right + 1]:
            right += 1
        return [float(axis[left]), float(axis[right])]

    return {
        "speeds": speeds.tolist(),
        "slip_ratio": slips.tolist(),
        "slip_angle": angles.tolist(),
        "c1_map": maps["c1"].tolist(),
        "c5_map": maps["c5"].tolist(),
        "c1_positive_slip_ratio": positive_interval(maps["c1"], slips),
        "c5_positive_slip_angle": positive_interval(maps["c5"], angles),
        "at_speed": float(speeds[mid]),
    }


# --- theory against simulation -------------------------------------------------------------

#: Horizon [s] and plant step [s] of each Lyapunov trial.
TRIAL_DURATION = 1.0
TRIAL_STEP = 1e-4
#: Below this V the error is inside the boundary layers and V is not required to fall further.
V_FLOOR = 1e-8
#: Lateral acceleration of a trial's steady steer, as a fraction of mu g (stays below the peak).
TRIAL_LATERAL_FRACTION = 0.4
#: Torque of a trial per wheel, as a fraction of mu Fz R (slip well below the peak).
TRIAL_TORQUE_FRACTION = 0.25


def simulate_lyapunov(vehicle: Vehicle, gains: ObserverGains, envelope: Envelope, trials: int = 200) -> dict:
    """From random initial errors inside the error box, is ``V = (vx~^2 + vy~^2 + r~^2)/2`` decreasing?

    Each trial drives the nominal plant with constant random steer, torques and friction
    from the envelope for ``TRIAL_DURATION``, the observer (same model) starting at
    ``truth - error``.  V "decreases" when it never rises from one 1 ms sample to the next
    until it has fallen below ``V_FLOOR``.
    """
    from vestim.physics.plant import IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
    from vestim.simulation.scenarios import Scenario
    from vestim.simulation.loop import run_scenario

    rng = np.random.default_rng(envelope.seed + 2)
    params = kernel_parameters(vehicle)
    static_loads = params.vehicle[LOAD_STATIC : LOAD_STATIC + 4]
    gravity = 9.80665
    decreasing = converged = left = inside_decreasing = 0
    worst_rise = 0.0
    for _ in range(trials):
        speed = rng.uniform(envelope.speed[0] + envelope.error_vx, envelope.speed[1])
        mu = rng.uniform(*envelope.mu, 4)
        steer_limit = min(max(abs(envelope.steer[0]), abs(envelope.steer[1])), TRIAL_LATERAL_FRACTION * mu.min() * gravity * vehicle.wheelbase / speed**2)
        steer = rng.uniform(-steer_limit, steer_limit)
        torque = rng.uniform(-TRIAL_TORQUE_FRACTION, TRIAL_TORQUE_FRACTION, 4) * mu * static_loads * vehicle.wheel_radius
        error = _error_box(envelope, 1, rng)[0]

        def inputs(t, steer=steer, torque=torque, mu=mu):
            table = np.zeros((t.shape[0], INPUT_SIZE))
            table[:, IN_STEER] = steer
            table[:, IN_TORQUE : IN_TORQUE + 4] = torque
            table[:, IN_MU : IN_MU + 4] = mu
            return table

        truth = (speed, 0.0, 0.0)
        scenario = Scenario(
            name="lyapunov-trial", summary="", duration=TRIAL_DURATION, inputs=inputs,
            truth_initial=truth, observer_initial=tuple(np.array(truth) - error), gains=gains,
        )
        c = run_scenario(scenario, vehicle, gains, dt=TRIAL_STEP).columns
        v = 0.5 * ((c["vx"] - c["vx_hat"]) ** 2 + (c["vy"] - c["vy_hat"]) ** 2 + (c["yaw_rate"] - c["yaw_rate_hat"]) ** 2)
        above = np.flatnonzero(v > V_FLOOR)
        span = v[: above[-1] + 2] if above.size else v[:1]
        rises = np.diff(span)
        worst_rise = max(worst_rise, float(rises.max(initial=0.0) / v[0]))
        decreasing += bool(np.all(rises <= 1e-12 * v[0]))
        converged += bool(v[-1] < 0.01 * v[0])
        slip = np.max([np.abs(c[f"omega_{w}"] * vehicle.wheel_radius / c["vx"] - 1.0) for w in ("fl", "fr", "rl", "rr")])
        sideslip = np.abs(np.arctan2(c["vy"], c["vx"])).max()
        outside = bool(slip > max(abs(envelope.slip_ratio[0]), envelope.slip_ratio[1]) or sideslip > max(np.abs(envelope.slip_angle)) or c["vx"].min() < envelope.speed[0])
        left += outside
        inside_decreasing += (not outside) and bool(np.all(rises <= 1e-12 * v[0]))
    return {
        "trials": trials,
        "decreasing": decreasing,
        "fraction_decreasing": decreasing / trials,
        "fraction_below_1_percent_at_end": converged / trials,
        "trials_leaving_envelope": left,
        "fraction_decreasing_inside_envelope": inside_decreasing / (trials - left) if trials > left else None,
        "largest_rise_relative_to_v0": worst_rise,
        "horizon_s": TRIAL_DURATION,
        "step_s": TRIAL_STEP,
        "v_floor": V_FLOOR,
    }


# --- the whole analysis --------------------------------------------------------------------


def analyse_stability(vehicle: Vehicle, gains: ObserverGains, envelope: Envelope | None = None, trials: int = 200, region: bool = True) -> StabilityReport:
    """Section 3 of the paper, computed for ``vehicle`` and ``gains`` over ``envelope``."""
    envelope = Envelope() if envelope is None else envelope
    c = error_constants(vehicle, envelope)
    check = check_constants(vehicle, envelope, c)
    force_x, force_y = check.largest_force_error
    yaw_error = envelope.error_yaw_rate

    def q_at(fraction):
        k_x = gains.k_vx / (fraction * force_x + gains.eta_force)  # eq 51
        k_y = gains.k_vy / (fraction * force_y + gains.eta_force)  # eq 52
        k_rr = gains.k_r / (fraction * yaw_error + gains.eta_yaw)  # eq 53
        return k_x, k_y, k_rr, q_matrix(c, k_x, k_y, k_rr)

    k_x, k_y, k_rr, q = q_at(1.0)
    minors = leading_minors(q)
    k_rr_min = smallest_k_rr(q, c[8])
    k_r_min = None if k_rr_min is None else max(k_rr_min, 0.0) * (yaw_error + gains.eta_yaw)
    interval = k_y_interval(c, k_x)
    k_vy_interval = None if interval is None else tuple(float(v * (force_y + gains.eta_force)) for v in interval)
    paper = k_y_paper_bound(c, k_x)
    all_negative = True
    k_r_min_all = 0.0
    for fraction in MAGNITUDE_FRACTIONS:
        _, _, _, q_f = q_at(fraction)
        all_negative &= is_negative_definite(leading_minors(q_f))
        needed = smallest_k_rr(q_f, c[8])
        if needed is None or k_r_min_all is None:
            k_r_min_all = None
        else:
            k_r_min_all = max(k_r_min_all, max(needed, 0.0) * (fraction * yaw_error + gains.eta_yaw))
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
    )


def _interval(values) -> str:
    return "none" if values is None else f"[{values[0]:.3g}, {values[1]:.3g}]"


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
        "k_r_min: " + (("none: c1 or c5 <= 0, the envelope reaches beyond the tyre peak and no gains give the guarantee"
                        if min(c[0], c[4]) <= 0 else "none: M1 < 0 < M2 fails, no k_r suffices (change k_vx, k_vy, see eq 62)")
                       if report.k_r_min is None else f"{report.k_r_min:.4g} rad/s^2 at the largest error")
        + ("" if report.k_r_min_all_magnitudes is None else f", {report.k_r_min_all_magnitudes:.4g} rad/s^2 for every error size"),
        "eq 62 (corrected, M2 > 0): " + ("no k_vy" if report.k_vy_interval is None else f"{report.k_vy_interval[0]:.4g} < k_vy < {report.k_vy_interval[1]:.4g} m/s^2")
        + ("" if report.k_vy_paper_bound is None else f"; as printed in the paper: k_vy > {report.k_vy_paper_bound:.4g} m/s^2"),
    ]
    region = report.certified_region
    if region:
        lines.append(
            f"certified region at {region['at_speed']:.3g} m/s straight ahead (grid {REGION_POINTS} points): c1 > 0 for slip ratio in "
            f"{_interval(region['c1_positive_slip_ratio'])}, c5 > 0 for slip angle in {_interval(region['c5_positive_slip_angle'])} rad "
            f"(the tyre peaks at slip {report.tyre_peaks[0]:.3g} and sin(alpha) {report.tyre_peaks[1]:.3g})"
        )
    check = report.lyapunov_check
    if check:
        lines.append(
            f"simulation: V decreased in {check['decreasing']} of {check['trials']} trials ({100 * check['fraction_decreasing']:.1f}%), "
            f"fell below 1% of V(0) within {check['horizon_s']:g} s in {100 * check['fraction_below_1_percent_at_end']:.1f}%; "
            f"{check['trials_leaving_envelope']} trials left the envelope (speed, slip or sideslip); "
            + ("" if check["fraction_decreasing_inside_envelope"] is None else f"of those that stayed in it, V decreased in {100 * check['fraction_decreasing_inside_envelope']:.1f}%")
        )
    return "\n".join(lines)
