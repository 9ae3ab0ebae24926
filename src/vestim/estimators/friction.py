"""The road friction, estimated online beside every model-based estimator (docs/friction.md).

One friction scale ``theta`` multiplies the friction an estimator is told (``mu_hat_i =
theta mu_i``: a log's ``mu_*`` columns, a scenario's, or the vehicle's nominal).  In vestim's
tyre model friction scales each curve's peak, so every tyre force, and the yaw moment, is
linear in ``theta``: ``M_z(x_hat; theta) = theta phi`` with ``phi = M_z(x_hat; 1)``.  The
yaw-moment balance ``I_z dr/dt = theta phi`` (eq 3) through one first-order filter ``1/(tau s + 1)``
on both sides (so that the measured yaw rate is never differentiated) gives a linear
regression, fitted by recursive least squares with forgetting::

    y     = I_z (r - r_f) / tau                   (F1)  the filtered I_z dr/dt, r_f = LPF(r)
                                                    (sampled: I_z (r_f,k+1 - r_f,k) / dt = I_z (r - r_f) / (tau + dt))
    phi_f = LPF(phi)                              (F2)
    e     = (y - theta phi_f) / sigma,  z = phi_f / sigma                           (F3, F4)
    P^-1 <- P^-1 lambda / (lambda + dt) + dt z^2,   theta <- theta + P dt z e       (F5)
    theta max_i mu_i in [lower, upper],   |d theta/dt| max_i mu_i <= rate_limit;   theta max_i mu_i >= |a|_f / g   (F6)

F5 and the first two limits of F6 act only while adapting; the last (the grip in use, ``|a|_f``
filtered as ``r_f``) at every sample: no road holds a car at more acceleration than its friction.

It adapts only when both gates hold (else ``frozen``): the estimator has converged
(``|m a_x - F_x_hat|``, ``|m a_y - F_y_hat|`` below ``force_gate`` and ``|r - r_hat|`` below
``yaw_gate``, for ``settle_time``), and the yaw moment excites the friction
(``|phi_f| > excitation``) while the car neither brakes nor drives hard (``-braking_gate <
a_x < driving_gate``: there the yaw moment hangs on the brake balance, combined slip and load
transfer, which a real car's model gets least right; the driving gate is
``combined_driving_gate`` for a vehicle whose tyres model combined slip).  The settings: :class:`~vestim.physics.adaptation.FrictionAdaptation`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.constants import GRAVITY
from vestim.errors import InputError
from vestim.layout import M_AX, M_AY, M_MU, M_YAW_RATE, MEASUREMENT_SIZE, WHEEL_COUNT
from vestim.physics.adaptation import DEFAULT_FRICTION, FrictionAdaptation
from vestim.physics.model import MASS, YAW_INERTIA
from vestim.physics.params import Vehicle

#: What ``--friction`` takes: the friction the estimator is told (``known``), or adapted online (``estimate``).
FRICTION_KNOWN_MODE = "known"
FRICTION_ESTIMATE_MODE = "estimate"
FRICTION_MODES = (FRICTION_KNOWN_MODE, FRICTION_ESTIMATE_MODE)
#: What the estimators do with a recorded drive's friction when nobody says (no ``--friction``):
#: use the friction they are told (the log's ``mu_*`` columns, else the vehicle's nominal).
#: Estimated online it made vy worse than vy = 0 on other cars than the one it was chosen on,
#: up to 40 times (docs/generalization.md); ``--friction estimate`` stays the opt-in.
LOG_FRICTION_DEFAULT = FRICTION_KNOWN_MODE
#: What tables and figures append to an estimator's name when it estimated the friction: ``smo+mu``.
ESTIMATED_SUFFIX = "+mu"

# --- per-sample friction status codes, and their labels (the ``friction_status`` column) ---
FRICTION_KNOWN = 0  # told, not estimated
FRICTION_FROZEN = 1  # estimated, held at this sample (a gate is closed)
FRICTION_ADAPTING = 2  # estimated, adapted at this sample
FRICTION_LABELS = ("known", "frozen", "adapting")

# --- layout of the settings array (from FrictionAdaptation) ---
A_LOWER = 0  # -
A_UPPER = 1  # -
A_FILTER_TIME = 2  # s
A_MOMENT_SCALE = 3  # N m
A_FORGETTING_TIME = 4  # s
A_GAIN_LIMIT = 5  # 1/s
A_EXCITATION = 6  # N m
A_FORCE_GATE = 7  # N
A_YAW_GATE = 8  # rad/s
A_SETTLE_TIME = 9  # s
A_BRAKING_GATE = 10  # m/s^2
A_RATE_LIMIT = 11  # 1/s
A_INVERSE_MOMENT_SCALE = 12  # 1/(N m), 1 / sigma (derived)
A_DRIVING_GATE = 13  # m/s^2
SETTINGS_SIZE = 14

# --- layout of the friction state ---
F_SCALE = 0  # -, theta
F_INFORMATION = 1  # s, P^-1: the inverse of the least-squares gain P
F_YAW_RATE_FILTERED = 2  # rad/s, r_f (NaN: not started)
F_MOMENT_FILTERED = 3  # N m, phi_f
F_SETTLED = 4  # s, how long the convergence gates have held
F_STATUS = 5  # the status code of the last step (FRICTION_FROZEN or FRICTION_ADAPTING)
F_ACCELERATION_FILTERED = 6  # m^2/s^4, the filtered ax^2 + ay^2 (the grip in use, squared, times g^2)
FRICTION_STATE_SIZE = 7

#: A step longer than this [s] is a gap in the data: the filters restart after it.
GAP_TIME = 0.5
#: 1/g [s^2/m]: the grip in use, |a| / g, without a division per sample.
INVERSE_GRAVITY = 1.0 / GRAVITY
#: Largest P^-1 [s] (the smallest gain: keeps P finite).
INFORMATION_CEILING = 1e9


def settings_array(settings: FrictionAdaptation, combined_slip: bool = False) -> np.ndarray:
    """The settings in the kernels' layout, for a vehicle whose tyres model combined slip or not (the driving gate)."""
    return np.array([
        settings.lower, settings.upper, settings.filter_time, settings.moment_scale, settings.forgetting_time,
        settings.gain_limit, settings.excitation, settings.force_gate, settings.yaw_gate, settings.settle_time, settings.braking_gate,
        settings.rate_limit, 1.0 / settings.moment_scale, settings.driving_gate_for(combined_slip),
    ])  # fmt: skip


def initial_friction_state(settings: FrictionAdaptation) -> np.ndarray:
    """The friction state before the first sample: ``theta = 1`` (the told friction), the largest gain."""
    state = np.zeros(FRICTION_STATE_SIZE)
    restart_friction(settings_array(settings), state)
    return state


@njit(cache=True, inline="always")
def restart_friction(settings, state):
    """Forget what was learnt: ``theta = 1``, the largest gain, the filters restarted at the next sample."""
    state[F_SCALE] = 1.0
    state[F_INFORMATION] = 1.0 / settings[A_GAIN_LIMIT]
    state[F_YAW_RATE_FILTERED] = math.nan
    state[F_MOMENT_FILTERED] = 0.0
    state[F_SETTLED] = 0.0
    state[F_STATUS] = FRICTION_FROZEN


@njit(cache=True, inline="always")
def told_row(state, measurement, row):
    """``row`` = ``measurement`` with the friction entries scaled by ``theta`` (the friction the estimator uses)."""
    for index in range(MEASUREMENT_SIZE):
        row[index] = measurement[index]
    for wheel in range(WHEEL_COUNT):
        row[M_MU + wheel] = state[F_SCALE] * measurement[M_MU + wheel]


@njit(cache=True, inline="always")
def highest_told_friction(measurement):
    """The largest friction ``max_i mu_i`` the row tells (the projection F6 bounds ``theta`` times it)."""
    highest = 0.0
    for wheel in range(WHEEL_COUNT):
        highest = max(highest, measurement[M_MU + wheel])
    return highest


@njit(cache=True, inline="always")
def fastest_friction_step(settings, highest, dt):
    """The largest change of ``theta`` over ``dt`` [s] (F6: ``rate_limit`` per second on ``theta max_i mu_i``)."""
    return settings[A_RATE_LIMIT] * dt / highest


@njit(cache=True, inline="always")
def adapt_friction(settings, state, vehicle, measurement, yaw_rate_hat, force_x_hat, force_y_hat, moment, dt):
    """One step of eqs F1-F6 over ``dt`` [s]: ``theta``, the filters and the status code in ``state``.

    ``force_x_hat, force_y_hat`` [N] are the model's at the estimate with the friction
    ``theta mu_i`` (for the convergence gate), ``moment`` [N m] its yaw moment at the told
    friction ``mu_i`` (``phi``); ``measurement`` is the row as told.
    """
    yaw_rate = measurement[M_YAW_RATE]
    if dt > GAP_TIME or math.isnan(state[F_YAW_RATE_FILTERED]):  # the first sample, or a gap in the data: the filters restart
        state[F_YAW_RATE_FILTERED] = yaw_rate
        state[F_MOMENT_FILTERED] = 0.0
        state[F_ACCELERATION_FILTERED] = 0.0
        state[F_SETTLED] = 0.0
        state[F_STATUS] = FRICTION_FROZEN
        return
    scale, information, yaw_rate_filtered, moment_filtered = state[F_SCALE], state[F_INFORMATION], state[F_YAW_RATE_FILTERED], state[F_MOMENT_FILTERED]
    tau = settings[A_FILTER_TIME]
    rate = 1.0 / (tau + dt)  # the filters' step over dt is dt * rate (backward Euler: stable at any dt)
    gate = settings[A_FORCE_GATE]
    converged = (
        abs(vehicle[MASS] * measurement[M_AX] - force_x_hat) < gate
        and abs(vehicle[MASS] * measurement[M_AY] - force_y_hat) < gate
        and abs(yaw_rate - yaw_rate_hat) < settings[A_YAW_GATE]
    )
    settled = state[F_SETTLED] + dt if converged else 0.0
    status = FRICTION_FROZEN
    highest = highest_told_friction(measurement)
    excited = abs(moment_filtered) > settings[A_EXCITATION] and -settings[A_BRAKING_GATE] < measurement[M_AX] < settings[A_DRIVING_GATE]
    if settled >= settings[A_SETTLE_TIME] and excited and highest > 0.0:
        status = FRICTION_ADAPTING
        measured = vehicle[YAW_INERTIA] * rate * (yaw_rate - yaw_rate_filtered)  # F1: I_z (r_f,k+1 - r_f,k) / dt
        regressor = moment_filtered * settings[A_INVERSE_MOMENT_SCALE]  # F4
        error = (measured - scale * moment_filtered) * settings[A_INVERSE_MOMENT_SCALE]  # F3
        forgetting = settings[A_FORGETTING_TIME]
        information = min(max(information * forgetting / (forgetting + dt) + dt * regressor * regressor, 1.0 / settings[A_GAIN_LIMIT]), INFORMATION_CEILING)  # F5
        candidate = scale + dt * regressor * error / information  # F5
        candidate = min(max(candidate, settings[A_LOWER] / highest), settings[A_UPPER] / highest)  # F6: within [lower, upper] ...
        step = fastest_friction_step(settings, highest, dt)  # ... and at most rate_limit per second
        scale = min(max(candidate, scale - step), scale + step)
    blend = dt * rate
    accelerations = state[F_ACCELERATION_FILTERED] + blend * (measurement[M_AX] * measurement[M_AX] + measurement[M_AY] * measurement[M_AY] - state[F_ACCELERATION_FILTERED])
    available = GRAVITY * scale * highest
    if highest > 0.0 and accelerations > available * available:  # F6: never below the grip in use, adapting or not (physics: |a| <= mu g)
        scale = min(math.sqrt(accelerations) * INVERSE_GRAVITY / highest, settings[A_UPPER] / highest)
    state[F_ACCELERATION_FILTERED] = accelerations
    state[F_SCALE] = scale if math.isfinite(scale) else 1.0
    state[F_INFORMATION] = information
    state[F_SETTLED] = settled
    state[F_YAW_RATE_FILTERED] = yaw_rate_filtered + blend * (yaw_rate - yaw_rate_filtered)
    state[F_MOMENT_FILTERED] = moment_filtered + blend * (moment - moment_filtered)
    state[F_STATUS] = status


class FrictionTracker:
    """An estimator's friction: the settings and state its kernels take, or none (``known``).

    ``FrictionTracker(None, vehicle)`` is the told friction (``adapts`` false; the arrays are still
    there, so that one compiled loop serves both); ``FrictionTracker(settings, vehicle)`` adapts,
    with the driving gate for the vehicle's tyres (combined slip or not).
    """

    def __init__(self, settings: FrictionAdaptation | None, vehicle: Vehicle):
        if settings is not None and not isinstance(settings, FrictionAdaptation):
            raise TypeError(f"friction must be a vestim FrictionAdaptation or None, got {type(settings).__name__}")
        self.adapts = settings is not None
        self.options = settings
        chosen = DEFAULT_FRICTION if settings is None else settings
        self.settings = settings_array(chosen, vehicle.combined_slip is not None)
        self.state = initial_friction_state(chosen)

    def freeze(self) -> None:
        """A sample not used: the friction is held (status ``frozen``)."""
        self.state[F_STATUS] = FRICTION_FROZEN

    def status(self) -> int:
        """The friction status code of the last step."""
        return int(self.state[F_STATUS]) if self.adapts else FRICTION_KNOWN

    def used(self, row: np.ndarray) -> tuple[float, ...]:
        """The friction used per wheel with the measurement ``row``: ``theta mu_i``."""
        scale = float(self.state[F_SCALE]) if self.adapts else 1.0
        return tuple(scale * float(row[M_MU + wheel]) for wheel in range(WHEEL_COUNT))


def friction_labels(codes: np.ndarray):
    """Per-sample friction status (``known``, ``frozen``, ``adapting``) as a pandas.Categorical."""
    import pandas as pd

    return pd.Categorical.from_codes(np.asarray(codes, dtype=np.int8).reshape(-1), categories=list(FRICTION_LABELS), validate=False)


def adaptation_for(mode: str, settings: FrictionAdaptation | None = None) -> FrictionAdaptation | None:
    """What an estimator estimates the friction with in ``mode`` (checked): ``settings`` (default the defaults) for ``estimate``, None for ``known``."""
    if check_friction_mode(mode) != FRICTION_ESTIMATE_MODE:
        return None
    return DEFAULT_FRICTION if settings is None else settings


def check_friction_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`FRICTION_MODES`, else an :class:`~vestim.errors.InputError` naming them."""
    if mode not in FRICTION_MODES:
        raise InputError(f"friction must be one of {', '.join(FRICTION_MODES)}, got {mode!r}")
    return mode
