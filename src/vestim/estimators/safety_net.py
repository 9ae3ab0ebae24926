"""The safety net after every estimator of a log: the trivial answers lead where they are the better ones.

Two rules applied to the estimate of any estimator (its state is not changed: this is what the
log's estimate reports, not what the observer integrates; an exported C or FMU is the estimator
alone, ``vestim estimate --safety-net off``; so are an estimator's streaming ``step()`` and the
studies, ``run``, ``compare``, ``validate`` and ``tune``, which score the estimators
themselves).  docs/generalization.md shows what they do on cars, roads and drives they were
not chosen on.

**vx: the wheel speeds at free rolling.**  A wheel that neither drives nor brakes rolls at the
speed of its centre, ``omega_i R = V_x,i``, the wheel-frame velocity of the model's own
kinematics (:func:`vestim.physics.model.wheel_frame_velocity`, eq 25).  Each wheel then says
what vx is, given the estimate's vy and yaw rate::

    vx_i = vx_hat + (omega_i R - V_x,i(vx_hat, vy_hat, r_hat)) / cos(delta_i)

(``V_x,i`` is affine in vx with slope ``cos(delta_i)``).  The car rolls freely where the measured
``|a_x|``, the sample's and low-passed, is below :data:`FREE_ROLLING_ACCELERATION` (the accelerometer measures the
tyres' force per mass, grade included: their longitudinal slip is small), the axles agree within
:data:`AXLE_AGREEMENT` (no axle drives or brakes) and the four wheels within :data:`WHEEL_AGREEMENT`
(none spins or locks).  There vx follows the mean of the ``vx_i``: the estimator's vx (smoothed,
:data:`SMOOTH_TIME`) plus a correction ``c`` low-passed towards the wheels (:data:`FOLLOW_TIME`),
which removes an estimator's slow vx error (an ax bias integrated, a radius read as slip) and
keeps the wheel-speed noise low.  Elsewhere the estimator leads and ``c`` fades
(:data:`RELEASE_TIME`): no step in vx at the change.  ``vx_source`` says which leads:
``wheels`` or ``estimator``.

**vy: towards 0 where the kinematics contradict the model.**  Whatever the model, the lateral
velocity obeys ``dvy/dt = a_y - vx r``: integrated, that is exact but for a drift (an ay bias,
a bank), so over a short band of time it tells how the true vy moved.  The estimator's vy less
that integral, high-passed twice (:data:`~vestim.estimators.uncertainty.KINEMATIC_TIME`: the drift, a ramp, and a constant
offset removed), is the part of the estimator's error the kinematics can see: nothing where the
model is right, the error of a wrong cornering stiffness or CG wherever vy changes.  Its power,
times :data:`~vestim.estimators.uncertainty.DOUBT_SCALE` (the error the band does not see), is the doubt ``E``; against the
estimate's own power ``V = vy_hat^2`` (both low-passed, :data:`~vestim.estimators.uncertainty.DOUBT_TIME`) the weight::

    w = max(0, 1 - E / V),   vy = w vy_hat

is the positive-part James-Stein shrinkage towards the trivial vy = 0: 1 where the estimate
stands out of its doubt, less where it does not.  ``vy_weight`` gives ``w`` per sample.  The
band, the scale and the time constant were chosen on the ``tune`` half of the generalization
table (benchmarks/generalization.py).

The yaw rate is the estimator's.  A sample whose measurement row or estimate is not finite
changes nothing: vx keeps the last correction (``estimator`` leads), vy the last weight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from vestim.errors import InputError
from vestim.estimators.uncertainty import B_DOUBT, BAND_STATE_SIZE, DOUBT_TIME, after_safety_net, band_state, kinematic_band, low_pass
from vestim.layout import E_VX, E_VY, E_YAW_RATE, M_AX, M_AY, M_OMEGA, M_STEER, M_YAW_RATE, WHEEL_COUNT
from vestim.physics.model import WHEEL_RADIUS, WHEEL_STEER, kernel_parameters, wheel_frame_velocity
from vestim.physics.params import Vehicle

#: What ``--safety-net`` takes: the rules of the module docstring after the estimator, or the estimator's estimate as it is.
SAFETY_NET_MODES = (SAFETY_NET_ON := "on", SAFETY_NET_OFF := "off")
#: The default of a log's estimate.
SAFETY_NET_DEFAULT = SAFETY_NET_ON

# --- vx: the wheel speeds at free rolling ---
#: |a_x| [m/s^2], low-passed, below which the tyres' longitudinal slip is negligible: the car rolls freely.
FREE_ROLLING_ACCELERATION = 0.5
#: Largest spread [m/s] (max - min) of the four wheels' vx_i at free rolling, beyond which a wheel spins or locks.
WHEEL_AGREEMENT = 0.3
#: Largest |front axle's mean vx_i - rear axle's| [m/s], low-passed, at free rolling: beyond it an axle drives or brakes.
AXLE_AGREEMENT = 0.05
#: Time constant [s] with which vx follows the wheels at free rolling.
FOLLOW_TIME = 0.2
#: Time constant [s] of the filters on ax, the axles' difference and the free-rolling flag.
GATE_TIME = 0.2
#: Time constant [s] with which the wheels' correction fades once the car no longer rolls freely.
RELEASE_TIME = 1.0
#: Time constant [s] of the smoothing of the estimator's own vx where the wheels lead (a switching observer's jitter at a low rate).
SMOOTH_TIME = 0.05
#: Time constant [s] of the low-passed power of vy in the weight (that of the doubt too: vestim.estimators.uncertainty).
POWER_TIME = DOUBT_TIME
#: ``vx_source`` codes and labels.
SOURCE_ESTIMATOR, SOURCE_WHEELS = 0, 1
SOURCE_LABELS = ("estimator", "wheels")
#: The wheels fl, fr come first: the front axle; rl, rr the rear.
FRONT_WHEELS = 2

# the state, carried between parts (one flat array)
(S_CORRECTION,  # m/s, the wheels' correction of vx
 S_PREVIOUS_TIME,  # s, the last usable sample (NaN before one)
 S_AX,  # m/s^2, measured ax low-passed (GATE_TIME)
 S_AXLES,  # m/s, front minus rear axle's mean vx_i, low-passed (GATE_TIME)
 S_SMOOTHED,  # m/s, the estimator's vx low-passed (SMOOTH_TIME)
 S_SHARE,  # -, the share of the smoothed vx in the output: the free-rolling flag low-passed (GATE_TIME)
 S_POWER,  # m^2/s^2, vy_hat^2 low-passed (POWER_TIME)
 S_WEIGHT,  # -, the last weight of vy
 S_BAND) = range(9)  # fmt: skip  # from S_BAND: the state of the kinematic band (vestim.estimators.uncertainty.kinematic_band)
STATE_SIZE = S_BAND + BAND_STATE_SIZE


def initial_state() -> np.ndarray:
    """The state before a log's first sample."""
    state = np.zeros(STATE_SIZE)
    state[S_PREVIOUS_TIME] = math.nan
    state[S_BAND:] = band_state()
    return state


@njit(cache=True, error_model="numpy", inline="always")
def _wheels(vehicle, row, vx, vy, yaw_rate):
    """``(lowest, highest, mean, front - rear mean)`` of the wheels' ``vx_i`` [m/s] (module docstring)."""
    lowest, highest, total, axles = math.inf, -math.inf, 0.0, 0.0
    for wheel in range(WHEEL_COUNT):
        angle = vehicle[WHEEL_STEER + wheel] * row[M_STEER]
        cos_steer = math.cos(angle)
        v_wheel_x = wheel_frame_velocity(vehicle, wheel, vx, vy, yaw_rate, cos_steer, math.sin(angle))[0]
        implied = vx + (row[M_OMEGA + wheel] * vehicle[WHEEL_RADIUS] - v_wheel_x) / cos_steer
        lowest, highest, total = min(lowest, implied), max(highest, implied), total + implied
        axles += implied if wheel < FRONT_WHEELS else -implied
    return lowest, highest, total / WHEEL_COUNT, axles / FRONT_WHEELS


@njit(cache=True, error_model="numpy")
def apply_safety_net(vehicle, times, rows, estimates, state, sources, weights):
    """The safety net (module docstring) over samples of a log, ``estimates`` (n, 3) changed in place.

    ``vehicle``: the model's kernel array; ``times`` (n,) [s]; ``rows`` (n, MEASUREMENT_SIZE) the
    measurement rows; ``state`` (:data:`STATE_SIZE`,: :func:`initial_state`) carried over;
    ``sources`` (n,) uint8, the ``vx_source`` code of each sample, and ``weights`` (n,), the
    weight of vy, written.  The vx output is ``vx_hat + s (vx_smoothed - vx_hat) + c`` (``s`` the
    free-rolling flag low-passed), the vy output ``w vy_hat``.
    """
    for k in range(times.shape[0]):
        sources[k] = SOURCE_ESTIMATOR
        row = rows[k]
        vx, vy, yaw_rate = estimates[k, E_VX], estimates[k, E_VY], estimates[k, E_YAW_RATE]
        lowest, highest, wheels, axles = _wheels(vehicle, row, vx, vy, yaw_rate)
        if not (math.isfinite(row[M_AX]) and math.isfinite(wheels) and math.isfinite(axles) and math.isfinite(vy) and math.isfinite(yaw_rate)):
            estimates[k, E_VX], estimates[k, E_VY], weights[k] = vx + state[S_CORRECTION], state[S_WEIGHT] * vy, state[S_WEIGHT]
            continue
        if math.isfinite(state[S_PREVIOUS_TIME]):
            dt = times[k] - state[S_PREVIOUS_TIME]
        else:  # the first usable sample: the filters start on it
            dt = 0.0
            state[S_AX], state[S_AXLES], state[S_SMOOTHED], state[S_POWER] = row[M_AX], axles, vx, vy * vy
        state[S_PREVIOUS_TIME] = times[k]
        state[S_AX] = low_pass(state[S_AX], row[M_AX], dt, GATE_TIME)
        state[S_AXLES] = low_pass(state[S_AXLES], axles, dt, GATE_TIME)
        state[S_SMOOTHED] = low_pass(state[S_SMOOTHED], vx, dt, SMOOTH_TIME)
        rolling = (
            max(abs(state[S_AX]), abs(row[M_AX])) < FREE_ROLLING_ACCELERATION  # the sample's own ax too: a brake applied ends it at once
            and abs(state[S_AXLES]) < AXLE_AGREEMENT
            and highest - lowest < WHEEL_AGREEMENT
        )
        state[S_SHARE] = low_pass(state[S_SHARE], 1.0 if rolling else 0.0, dt, GATE_TIME)
        base = vx + state[S_SHARE] * (state[S_SMOOTHED] - vx)
        if rolling:
            state[S_CORRECTION] = low_pass(state[S_CORRECTION], wheels - base, dt, FOLLOW_TIME)
            sources[k] = SOURCE_WHEELS
        else:
            state[S_CORRECTION] = low_pass(state[S_CORRECTION], 0.0, dt, RELEASE_TIME)
        estimates[k, E_VX] = base + state[S_CORRECTION]
        # vy: the estimator's error the kinematics see (two first-order high-passes of vy_hat - integral of (a_y - vx r)), its doubt
        band = state[S_BAND:]
        kinematic_band(band, dt, vy, row[M_AY], vx, row[M_YAW_RATE])
        doubt = band[B_DOUBT]
        state[S_POWER] = low_pass(state[S_POWER], vy * vy, dt, POWER_TIME)
        state[S_WEIGHT] = max(0.0, 1.0 - doubt / state[S_POWER]) if state[S_POWER] > 0.0 else 0.0
        weights[k] = state[S_WEIGHT]
        estimates[k, E_VY] = state[S_WEIGHT] * vy


class SafetyNet:
    """The safety net over consecutive parts of one log (:meth:`apply`), its state carried over."""

    def __init__(self, vehicle: Vehicle):
        self._vehicle = kernel_parameters(vehicle).vehicle
        self._state = initial_state()

    def apply(self, times: np.ndarray, rows: np.ndarray, estimates: np.ndarray, outputs: "NetOutputs", std: np.ndarray | None = None) -> None:
        """:func:`apply_safety_net` on the next part: ``estimates`` (n, 3) changed in place, ``outputs`` written.

        ``std`` (n, STD_SIZE), the estimator's standard deviations, become the net's output's
        (:func:`~vestim.estimators.uncertainty.after_safety_net`), in place.
        """
        times, rows = np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(rows, dtype=float)
        estimator_vy = None if std is None else estimates[:, E_VY].copy()
        apply_safety_net(self._vehicle, times, rows, estimates, self._state, outputs.sources, outputs.weights)
        if std is not None:
            after_safety_net(estimator_vy, outputs.weights, estimates, std)


@dataclass(frozen=True)
class NetOutputs:
    """What the safety net writes per sample of a log (or of a part of one: :meth:`part`)."""

    sources: np.ndarray  # uint8 (n,): the vx_source code
    weights: np.ndarray  # (n,): the weight of vy [-]

    @classmethod
    def empty(cls, count: int) -> "NetOutputs":
        return cls(np.empty(count, dtype=np.uint8), np.empty(count))

    def part(self, start: int, stop: int) -> "NetOutputs":
        """Views of samples ``start .. stop - 1``."""
        return NetOutputs(self.sources[start:stop], self.weights[start:stop])

    def fields(self) -> dict:
        """The :class:`~vestim.estimators.base.EstimateResult` fields it gives: ``vx_source`` (labels) and ``vy_weight``."""
        return {"vx_source": source_labels(self.sources), "vy_weight": self.weights}


@dataclass
class NetTally:
    """How the safety net led over a log, a part at a time (:meth:`add`): the samples where the wheels led vx, the vy weights' sum."""

    samples: int = 0
    wheels: int = 0
    weights: float = 0.0

    def add(self, result) -> None:
        """Count an :class:`~vestim.estimators.base.EstimateResult` (one without the net's fields adds nothing)."""
        if result.vx_source is None or result.vy_weight is None:
            return
        self.samples += result.vy_weight.size
        self.wheels += int(np.count_nonzero(np.asarray(result.vx_source.codes) == SOURCE_WHEELS))
        self.weights += float(np.sum(result.vy_weight))

    def summary(self) -> str:
        """One phrase for a log's summary line: ``off``, or how often the wheels led vx and how much of the estimator's vy was kept."""
        if not self.samples:
            return SAFETY_NET_OFF
        return f"wheels lead vx on {100.0 * self.wheels / self.samples:.0f}% of the samples, vy kept {self.weights / self.samples:.2f} on average"


def source_labels(codes: np.ndarray):
    """Per-sample ``vx_source`` (``estimator`` or ``wheels``) as a pandas.Categorical."""
    import pandas as pd

    return pd.Categorical.from_codes(np.asarray(codes, dtype=np.int8).reshape(-1), categories=list(SOURCE_LABELS), validate=False)


def check_safety_net_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`SAFETY_NET_MODES`, else an :class:`~vestim.errors.InputError` naming them."""
    if mode not in SAFETY_NET_MODES:
        raise InputError(f"safety_net must be one of {', '.join(SAFETY_NET_MODES)}, got {mode!r}")
    return mode


__all__ = ["SAFETY_NET_DEFAULT", "SAFETY_NET_MODES", "NetOutputs", "NetTally", "SafetyNet", "apply_safety_net", "check_safety_net_mode", "initial_state", "source_labels"]
