"""Sensor offsets estimated online: ax, ay and yaw-rate biases and the steering offset, removed before any estimator.

Each offset ``b`` is a bounded random walk (``db/dt`` white, rate ``drift``; ``|b| <= bound``)
learnt by a scalar Kalman filter from a pseudo-measurement ``z = b + noise`` that a relation
between the measured signals gives, only where that relation holds.  The signals are first
low-passed (time constant ``filter_time``) and their rates taken from the filtered values.

Moving steadily (speed ``v`` above ``min_speed``; yaw acceleration, jerks and steer rate below
their gates for ``settle_time``) and rolling freely (``|a_x|`` below ``free_rolling``: no drive
or brake slip, so that ``v``, the mean wheel speed times the radius, is the speed):

- **ay bias** (an accelerometer bias, and the road's bank): ``a_y = dvy/dt + vx r`` with
  ``dvy/dt = 0`` in a steady state, so ``z = a_y,m - v (r_m - b_r)``: kinematic, no tyre
  model.  The gyro's yaw rate, not the wheels' (whose noise, times the speed, would be
  learnt as an ay bias); a gyro bias not yet learnt enters as ``v`` times it.
- **steering offset**: the steady-state steer of the linear single-track model,
  ``delta = r (L / v + K v)`` with the understeer gradient ``K = m / L (lr / C_f - lf / C_r)``
  from the vehicle's tyre curves, so ``z = delta_m - (r_m - b_r)(L / v + K v)``; only where
  ``|a_y|`` is below ``linear_range``.
- **yaw-rate bias**: the rear wheels' speed difference, ``r = R (omega_rr - omega_rl) / t_r``,
  so ``z = r_m - r_wheels``.
- **ax bias** (an accelerometer bias, and the road's grade): ``a_x = dvx/dt - vy r`` with
  ``vy r`` small, so ``z = a_x,m - dv/dt``.

Standing still (``v`` below ``still_speed`` for ``settle_time``): ``z = a_x,m``, ``a_y,m`` and
``r_m``: a car at rest measures only its offsets (and the slope it stands on).

Each update uses the offsets of the other channels as they are; nothing about the tyres enters
except through ``K``.  Where no relation holds (a lane change, hard braking) the offsets hold
and their variance grows, never beyond its initial value (``bound`` squared).  A step
longer than :data:`MAX_GAP` restarts the filters (the offsets are kept); a sample with a
non-finite signal changes nothing and is corrected with the offsets as they are.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from vestim.constants import GRAVITY
from vestim.layout import M_AX, M_AY, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
from vestim.physics.offsets import DEFAULT_OFFSETS, OffsetTracking

#: What ``--offsets`` takes: the sensor offsets not estimated, or estimated online and removed.
OFFSET_MODES = (OFFSETS_OFF := "off", "estimate")
#: A step longer than this [s] is a gap in the data: the filters restart.
MAX_GAP = 0.5

# the filtered signals, in the state: ax, ay, yaw rate, steer, speed, the rear wheels' yaw rate
SIGNAL_AX, SIGNAL_AY, SIGNAL_YAW_RATE, SIGNAL_STEER, SIGNAL_SPEED, SIGNAL_WHEEL_YAW_RATE = range(6)
SIGNAL_COUNT = 6
# the offsets, in OFFSET_CHANNELS order
OFFSET_AX, OFFSET_AY, OFFSET_YAW_RATE, OFFSET_STEER = range(4)
OFFSET_COUNT = 4
# the tracker's state (one flat array, carried between parts)
O_FILTERED = 0  # SIGNAL_COUNT entries
O_RATE = O_FILTERED + SIGNAL_COUNT  # SIGNAL_COUNT entries: d/dt of the filtered signals
O_STEADY_TIME = O_RATE + SIGNAL_COUNT  # s the car has been steady
O_STILL_TIME = O_STEADY_TIME + 1  # s the car has stood still
O_PREVIOUS_TIME = O_STILL_TIME + 1  # s, the last sample used
O_STARTED = O_PREVIOUS_TIME + 1  # 1 once the filters hold a sample
O_OFFSET = O_STARTED + 1  # OFFSET_COUNT entries
O_VARIANCE = O_OFFSET + OFFSET_COUNT  # OFFSET_COUNT entries
STATE_SIZE = O_VARIANCE + OFFSET_COUNT
# the settings and the vehicle, as the kernel takes them (one flat array)
(P_FILTER_TIME, P_SETTLE_TIME, P_MIN_SPEED, P_STILL_SPEED, P_STILL_ACCELERATION, P_YAW_ACCELERATION_GATE, P_LATERAL_JERK_GATE,
 P_LONGITUDINAL_JERK_GATE, P_STEER_RATE_GATE, P_LINEAR_RANGE, P_FREE_ROLLING, P_WHEELBASE, P_UNDERSTEER, P_WHEEL_RADIUS, P_TRACK_REAR) = range(15)  # fmt: skip
P_BOUND = 15  # OFFSET_COUNT entries
P_DRIFT = P_BOUND + OFFSET_COUNT
P_NOISE = P_DRIFT + OFFSET_COUNT
PARAMETER_SIZE = P_NOISE + OFFSET_COUNT


def understeer_gradient(vehicle) -> float:
    """``K = m / L (lr / C_f - lf / C_r)`` [rad per m/s^2]: the axles' cornering stiffnesses at zero slip from the lateral curves and the static loads."""
    load_front = vehicle.mass * GRAVITY * vehicle.lr / vehicle.wheelbase
    load_rear = vehicle.mass * GRAVITY * vehicle.lf / vehicle.wheelbase
    stiffness_front = vehicle.tyre_front.lateral.slope_at_zero * load_front  # B C D per unit load, times the load
    stiffness_rear = vehicle.tyre_rear.lateral.slope_at_zero * load_rear
    return vehicle.mass / vehicle.wheelbase * (vehicle.lr / stiffness_front - vehicle.lf / stiffness_rear)


def offset_parameters(vehicle, settings: OffsetTracking) -> np.ndarray:
    """The kernel's flat parameter array of ``settings`` on ``vehicle``."""
    parameters = np.empty(PARAMETER_SIZE)
    parameters[:P_WHEELBASE] = (
        settings.filter_time, settings.settle_time, settings.min_speed, settings.still_speed, settings.still_acceleration, settings.yaw_acceleration_gate,
        settings.lateral_jerk_gate, settings.longitudinal_jerk_gate, settings.steer_rate_gate, settings.linear_range, settings.free_rolling,
    )  # fmt: skip
    parameters[P_WHEELBASE : P_BOUND] = (vehicle.wheelbase, understeer_gradient(vehicle), vehicle.wheel_radius, vehicle.track_rear)
    parameters[P_BOUND : P_BOUND + OFFSET_COUNT] = settings.per_offset("bound")
    parameters[P_DRIFT : P_DRIFT + OFFSET_COUNT] = settings.per_offset("drift")
    parameters[P_NOISE : P_NOISE + OFFSET_COUNT] = settings.per_offset("noise")
    return parameters


def initial_offset_state(parameters: np.ndarray) -> np.ndarray:
    """No sample yet: offsets 0 with variance ``bound^2``."""
    state = np.zeros(STATE_SIZE)
    state[O_VARIANCE : O_VARIANCE + OFFSET_COUNT] = parameters[P_BOUND : P_BOUND + OFFSET_COUNT] ** 2
    return state


@njit(cache=True, error_model="numpy", inline="always")
def _learn(parameters, state, offset, observed, dt):
    """One scalar Kalman update of offset ``offset`` with the pseudo-measurement ``observed``; projected onto its bound."""
    noise = parameters[P_NOISE + offset]
    variance = state[O_VARIANCE + offset]
    gain = variance / (variance + noise * noise / dt)  # R_k = noise^2 / dt: the same learning rate at any sample rate
    bound = parameters[P_BOUND + offset]
    value = state[O_OFFSET + offset] + gain * (observed - state[O_OFFSET + offset])
    state[O_OFFSET + offset] = min(max(value, -bound), bound)
    state[O_VARIANCE + offset] = (1.0 - gain) * variance


@njit(cache=True, error_model="numpy", inline="always")
def _filter(parameters, state, signals, dt):
    """The first-order filters and their rates (backward Euler), restarted after a gap."""
    if state[O_STARTED] == 0.0 or dt > MAX_GAP:
        for index in range(SIGNAL_COUNT):
            state[O_FILTERED + index] = signals[index]
            state[O_RATE + index] = 0.0
        state[O_STEADY_TIME] = 0.0
        state[O_STILL_TIME] = 0.0
        state[O_STARTED] = 1.0
        return False
    weight = dt / (parameters[P_FILTER_TIME] + dt)
    for index in range(SIGNAL_COUNT):
        previous = state[O_FILTERED + index]
        current = previous + weight * (signals[index] - previous)
        state[O_FILTERED + index] = current
        state[O_RATE + index] += weight * ((current - previous) / dt - state[O_RATE + index])
    return True


@njit(cache=True, error_model="numpy")
def offset_step(parameters, state, t, row, signals):
    """Learn from one measurement row at time ``t`` (``signals``: a work array of SIGNAL_COUNT); ``state`` in place.  True if it was used."""
    speed = parameters[P_WHEEL_RADIUS] * 0.25 * (row[M_OMEGA] + row[M_OMEGA + 1] + row[M_OMEGA + 2] + row[M_OMEGA + 3])
    signals[SIGNAL_AX], signals[SIGNAL_AY], signals[SIGNAL_YAW_RATE], signals[SIGNAL_STEER] = row[M_AX], row[M_AY], row[M_YAW_RATE], row[M_STEER]
    signals[SIGNAL_SPEED] = speed
    signals[SIGNAL_WHEEL_YAW_RATE] = parameters[P_WHEEL_RADIUS] * (row[M_OMEGA + 3] - row[M_OMEGA + 2]) / parameters[P_TRACK_REAR]
    for index in range(SIGNAL_COUNT):
        if not np.isfinite(signals[index]):
            return False
    if not np.isfinite(t):
        return False
    dt = t - state[O_PREVIOUS_TIME]
    if state[O_STARTED] != 0.0 and not dt > 0.0:
        return False  # time not after the last sample used: nothing to learn from
    state[O_PREVIOUS_TIME] = t
    if not _filter(parameters, state, signals, dt):
        return True
    for offset in range(OFFSET_COUNT):  # the random walk, never more uncertain than at the start
        ceiling = parameters[P_BOUND + offset] ** 2
        state[O_VARIANCE + offset] = min(state[O_VARIANCE + offset] + parameters[P_DRIFT + offset] ** 2 * dt, ceiling)
    ax, ay, yaw_rate, steer = state[O_FILTERED + SIGNAL_AX], state[O_FILTERED + SIGNAL_AY], state[O_FILTERED + SIGNAL_YAW_RATE], state[O_FILTERED + SIGNAL_STEER]
    speed = state[O_FILTERED + SIGNAL_SPEED]
    steady = (
        speed > parameters[P_MIN_SPEED]
        and abs(state[O_RATE + SIGNAL_YAW_RATE]) < parameters[P_YAW_ACCELERATION_GATE]
        and abs(state[O_RATE + SIGNAL_AY]) < parameters[P_LATERAL_JERK_GATE]
        and abs(state[O_RATE + SIGNAL_AX]) < parameters[P_LONGITUDINAL_JERK_GATE]
        and abs(state[O_RATE + SIGNAL_STEER]) < parameters[P_STEER_RATE_GATE]
    )  # fmt: skip
    still = abs(speed) < parameters[P_STILL_SPEED] and abs(state[O_RATE + SIGNAL_SPEED]) < parameters[P_STILL_ACCELERATION]
    state[O_STEADY_TIME] = state[O_STEADY_TIME] + dt if steady else 0.0
    state[O_STILL_TIME] = state[O_STILL_TIME] + dt if still else 0.0
    settle = parameters[P_SETTLE_TIME]
    if state[O_STILL_TIME] >= settle:
        _learn(parameters, state, OFFSET_AX, ax, dt)
        _learn(parameters, state, OFFSET_AY, ay, dt)
        _learn(parameters, state, OFFSET_YAW_RATE, yaw_rate, dt)
    elif state[O_STEADY_TIME] >= settle and abs(ax - state[O_OFFSET + OFFSET_AX]) < parameters[P_FREE_ROLLING]:
        # rolling freely: the wheel speeds are the speed (no drive or brake slip)
        corrected_yaw_rate = yaw_rate - state[O_OFFSET + OFFSET_YAW_RATE]
        _learn(parameters, state, OFFSET_AY, ay - speed * corrected_yaw_rate, dt)
        if abs(ay - state[O_OFFSET + OFFSET_AY]) < parameters[P_LINEAR_RANGE]:
            steady_steer = corrected_yaw_rate * (parameters[P_WHEELBASE] / speed + parameters[P_UNDERSTEER] * speed)
            _learn(parameters, state, OFFSET_STEER, steer - steady_steer, dt)
        _learn(parameters, state, OFFSET_YAW_RATE, yaw_rate - state[O_FILTERED + SIGNAL_WHEEL_YAW_RATE], dt)
        _learn(parameters, state, OFFSET_AX, ax - state[O_RATE + SIGNAL_SPEED], dt)
    return True


@njit(cache=True, error_model="numpy", inline="always")
def correct_row(state, row):
    """``row`` with the offsets removed, in place."""
    row[M_AX] -= state[O_OFFSET + OFFSET_AX]
    row[M_AY] -= state[O_OFFSET + OFFSET_AY]
    row[M_YAW_RATE] -= state[O_OFFSET + OFFSET_YAW_RATE]
    row[M_STEER] -= state[O_OFFSET + OFFSET_STEER]


@njit(cache=True, error_model="numpy")
def compensate_part(parameters, state, times, rows, offsets):
    """Learn from and correct ``rows`` (n, MEASUREMENT_SIZE) in place, one after the other; the offsets used per sample into ``offsets`` (n, 4)."""
    signals = np.empty(SIGNAL_COUNT)
    for sample in range(times.shape[0]):
        offset_step(parameters, state, times[sample], rows[sample], signals)
        correct_row(state, rows[sample])
        for offset in range(OFFSET_COUNT):
            offsets[sample, offset] = state[O_OFFSET + offset]


def _writable_floats(array, shape) -> bool:
    return isinstance(array, np.ndarray) and array.dtype == np.float64 and array.shape == shape and array.flags.c_contiguous and array.flags.writeable


class OffsetCompensator:
    """The offsets of one drive, learnt and removed a part (or a sample) at a time; constructed valid.

    Parameters
    ----------
    vehicle : Vehicle
        For the wheel radius, the rear track, the wheelbase and the understeer gradient.
    settings : OffsetTracking, optional
        Gates, bounds, drifts and noises (default :data:`~vestim.physics.offsets.DEFAULT_OFFSETS`).
    """

    def __init__(self, vehicle, settings: OffsetTracking = DEFAULT_OFFSETS):
        if not isinstance(settings, OffsetTracking):
            raise TypeError(f"settings must be an OffsetTracking, got {type(settings).__name__}")
        self._parameters = offset_parameters(vehicle, settings)
        self._state = initial_offset_state(self._parameters)

    @property
    def offsets(self) -> tuple[float, float, float, float]:
        """The offsets now: ax [m/s^2], ay [m/s^2], yaw rate [rad/s], steer [rad]."""
        return tuple(float(value) for value in self._state[O_OFFSET : O_OFFSET + OFFSET_COUNT])

    def compensate(self, times, rows, offsets=None) -> np.ndarray:
        """Correct ``rows`` (n, MEASUREMENT_SIZE, C-contiguous floats) in place; returns the offsets used per sample (n, 4), into ``offsets`` if given.

        Rows, times or an ``offsets`` array of other shapes or types are a ``ValueError``.
        """
        times = np.ascontiguousarray(times, dtype=float)
        count = times.shape[0]
        if times.ndim != 1 or not _writable_floats(rows, (count, MEASUREMENT_SIZE)):
            raise ValueError(f"rows must be a C-contiguous, writable float64 array of shape ({count}, {MEASUREMENT_SIZE}) for {count} times")
        out = np.empty((count, OFFSET_COUNT)) if offsets is None else offsets
        if not _writable_floats(out, (count, OFFSET_COUNT)):
            raise ValueError(f"offsets must be a C-contiguous, writable float64 array of shape ({count}, {OFFSET_COUNT})")
        compensate_part(self._parameters, self._state, times, rows, out)
        return out


def remove_offsets(vehicle, settings: OffsetTracking | None, times, rows) -> np.ndarray | None:
    """The offsets of a whole log learnt and removed from ``rows`` in place (see :class:`OffsetCompensator`): (n, 4), or None (and ``rows`` untouched) without ``settings``."""
    return None if settings is None else OffsetCompensator(vehicle, settings).compensate(times, rows)


class OffsetCompensated:
    """A streaming estimator fed with offset-corrected samples: ``step(sample)`` gives its :class:`StateEstimate` with ``offsets``.

    ``OffsetCompensated(SlidingModeObserver(vehicle), vehicle)`` learns the offsets from each
    sample, removes them and steps the wrapped estimator, exactly as ``--offsets estimate``
    does over a log.
    """

    def __init__(self, estimator, vehicle, settings: OffsetTracking = DEFAULT_OFFSETS):
        if not callable(getattr(estimator, "step", None)):
            raise TypeError(f"estimator must have a step(sample) method, got {type(estimator).__name__}")
        self._estimator = estimator
        self._compensator = OffsetCompensator(vehicle, settings)

    def step(self, sample):
        if not math.isfinite(sample.t):
            return dataclasses.replace(self._estimator.step(sample), offsets=self._compensator.offsets)  # the estimator refuses it before anything is learnt from it
        row = np.ascontiguousarray(sample.to_row()).reshape(1, -1)
        self._compensator.compensate(np.array([sample.t]), row)
        corrected = dataclasses.replace(sample, ax=float(row[0, M_AX]), ay=float(row[0, M_AY]), yaw_rate=float(row[0, M_YAW_RATE]), steer=float(row[0, M_STEER]))
        return dataclasses.replace(self._estimator.step(corrected), offsets=self._compensator.offsets)


__all__ = ["OFFSET_MODES", "OffsetCompensated", "OffsetCompensator", "remove_offsets", "understeer_gradient"]
