"""What the EKF and the UKF share: the batch loop over a log, the batch API and the streaming class.

Each filter gives one compiled *cycle*, ``cycle(arguments, x, P, P0, previous, current, dt,
unit) -> (x, flags)``: predict from the previous sample used (its inputs held) over ``dt``,
update with ``current``, within the guard's rules; ``arguments`` is the filter's tuple of
kernel arrays (from its ``*_arguments(params, tuning)``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateArrays, EstimateResult, Sample, StateEstimate, batch_inputs, check_initial, default_initial, initial_from_measurement
from vestim.estimators.export_plan import CURRENT, PREVIOUS, STEP, ExportPlan, Group, Parameter, State
from vestim.estimators.friction import (
    A_FORGETTING_TIME,
    F_SCALE,
    F_STATUS,
    FRICTION_FROZEN,
    FRICTION_LABELS,
    FrictionTracker,
    adapt_friction,
    fastest_friction_step,
    highest_told_friction,
    restart_friction,
    told_row,
)
from vestim.estimators.guard import FLAG_RESET, FLAG_SKIPPED, flag_label, guard_estimate, plausible
from vestim.estimators.smo_equations import estimated_forces_at
from vestim.estimators.uncertainty import UncertaintyTracker
from vestim.physics.kalman_tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, M_MU, MEASUREMENT_SIZE, WHEEL_COUNT
from vestim.physics.model import MASS, UNIT_SIZE, WHEEL_RADIUS, YAW_INERTIA, kernel_parameters, unit_scratch
from vestim.physics.adaptation import FrictionAdaptation
from vestim.physics.params import Vehicle
from vestim.physics.uncertainty import UncertaintyModel


@njit(cache=True)
def guard_kalman(x, P, P0, measurement, vehicle):
    """The state rules of :mod:`vestim.estimators.guard` after a Kalman cycle; a reset state restarts ``P`` too."""
    flags = guard_estimate(x, measurement, vehicle[WHEEL_RADIUS])
    if flags & FLAG_RESET:
        P[:, :] = P0
    return flags


@njit(inline="always")
def consider_friction_change(P, rate_x, rate_y, rate_yaw, change, dt, memory, fastest):
    """``P`` widened in place for a change ``change`` of the friction scale over ``dt`` [s] (eq F8, docs/friction.md).

    The friction is a scalar filter beside the state's, without their cross-covariance, so
    ``P`` would not know that the model just changed. The model moves with the friction as
    ``g = (F_x / m, F_y / m, M_z / I_z)`` at the told friction (it is linear in it): ``M_z / I_z``
    in the process, ``F_x / m, F_y / m`` in the measurements, which hold vx, vy where
    ``h(x) = z``, so that a friction error ``d theta`` leaves them ``g d theta`` times the time
    constant ``1 / (d(F_y / m)/d vy)`` (about 0.35 s at 20 m/s on the default vehicle, B C D g / vx),
    of the order of the friction's memory ``lambda`` (0.3 s), which stands for it. The friction
    error the state carries is what the friction moved over its memory
    ``lambda`` (``memory``, the forgetting time), ``lambda dtheta/dt``, correlated over
    ``lambda``: process noise of density ``g g^T (lambda dtheta/dt)^2 lambda``, so that over
    the step ``P += g g^T lambda^3 change^2 / dt``. Nothing where the friction does not move.
    The change counts at most ``fastest``, the law's own fastest move over ``dt`` (its rate
    limit): a jump of the grip floor in one sample (a log's told friction dropping) is not a
    rate, and would widen ``P`` as ``1/dt``.
    docs/friction.md measures what the vx, vy part adds (``g = (0, 0, M_z / I_z)`` alone is the process's own sensitivity).
    """
    if change == 0.0 or dt <= 0.0:
        return
    change = min(max(change, -fastest), fastest)
    scale = math.sqrt(memory * memory * memory / dt)  # sqrt(lambda^3 / dt)
    v0, v1, v2 = scale * change * rate_x, scale * change * rate_y, scale * change * rate_yaw  # g d theta sqrt(lambda^3 / dt)
    if not (math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2)):
        return
    vector = (v0, v1, v2)
    for row in range(ESTIMATE_SIZE):
        for column in range(row + 1):
            added = vector[row] * vector[column]  # P += v v^T, written to both triangles: exactly symmetric
            P[row, column] += added
            if column != row:
                P[column, row] += added


@njit(inline="always")
def adaptive_cycle(cycle, arguments, settings, friction, x, P, P0, previous, current, dt, unit, told_previous, told_current):
    """``cycle`` with the friction ``theta mu_i`` (:mod:`vestim.estimators.friction`), ``theta`` then adapted at the updated state.

    ``P`` is then widened for the friction's change (:func:`consider_friction_change`), unless the state was reset.

    ``told_previous``, ``told_current`` (float64[MEASUREMENT_SIZE]) are scratch for the rows
    the cycle uses.  A reset state restarts the friction too.
    """
    told_row(friction, previous, told_previous)
    told_row(friction, current, told_current)
    x, flags = cycle(arguments, x, P, P0, told_previous, told_current, dt, unit)
    vehicle, tyre = arguments[0], arguments[1]
    told_x, told_y, told_moment = estimated_forces_at(vehicle, tyre, x[E_VX], x[E_VY], x[E_YAW_RATE], current, unit)  # at the told friction
    scale = friction[F_SCALE]
    adapt_friction(settings, friction, vehicle, current, x[E_YAW_RATE], scale * told_x, scale * told_y, told_moment, dt)
    if flags & FLAG_RESET:
        restart_friction(settings, friction)  # P is P0 again: nothing to consider
    else:
        highest = highest_told_friction(current)
        if highest > 0.0:
            fastest = fastest_friction_step(settings, highest, dt)  # the law's fastest move of theta over dt (F6)
            consider_friction_change(P, told_x / vehicle[MASS], told_y / vehicle[MASS], told_moment / vehicle[YAW_INERTIA], friction[F_SCALE] - scale, dt, settings[A_FORGETTING_TIME], fastest)
    return x, flags


@njit(inline="always")
def kalman_batch(cycle, arguments, settings, friction, adapt, times, measurements, x, P, P0, carry, carry_time, out, own_std, flags, mu_out, friction_out):
    """Estimates at every sample into ``out`` (n, 3), their standard deviations ``sqrt(diag P)`` into ``own_std`` (n, 3) and the guard's flags, ``cycle`` once per usable sample.

    A log may come in parts: ``carry`` (MEASUREMENT_SIZE,) and ``carry_time`` (1,) hold the
    last sample used before this part and its time (NaN: none yet), and are updated at the end,
    so that a log in parts gives what it gives whole.  Inlined into each filter's compiled batch
    function, which names its ``cycle``: numba caches that function (a compiled function that
    takes another as an argument is compiled again in every process).  A sample that is not
    plausible is not used: the estimate and covariance are held and the next usable sample
    predicts over the gap.  With ``adapt`` the friction is adapted (:func:`adaptive_cycle`);
    ``mu_out[k]`` is the friction used with sample k, ``friction_out[k]`` its status.
    """
    unit = unit_scratch()
    told_previous = np.empty(MEASUREMENT_SIZE)
    told_current = np.empty(MEASUREMENT_SIZE)
    last = -1  # the last sample of this part used: its inputs drive the prediction to the next one
    for k in range(times.shape[0]):
        if adapt:  # else the runner copies the told friction (EstimateArrays.told)
            for wheel in range(WHEEL_COUNT):
                mu_out[k, wheel] = friction[F_SCALE] * measurements[k, M_MU + wheel]
        if not plausible(measurements[k]):
            flags[k] = FLAG_SKIPPED  # not used: the estimate and covariance are held
            friction[F_STATUS] = FRICTION_FROZEN
        else:
            if last >= 0:
                dt, previous = times[k] - times[last], measurements[last]
            elif math.isnan(carry_time[0]):
                dt, previous = 0.0, measurements[k]  # the first sample used: no prediction
            else:
                dt, previous = times[k] - carry_time[0], carry
            if adapt:
                x, flags[k] = adaptive_cycle(cycle, arguments, settings, friction, x, P, P0, previous, measurements[k], dt, unit, told_previous, told_current)
            else:
                x, flags[k] = cycle(arguments, x, P, P0, previous, measurements[k], dt, unit)
            last = k
        if adapt:
            friction_out[k] = int(friction[F_STATUS])
        out[k] = x
        for state in range(ESTIMATE_SIZE):
            own_std[k, state] = math.sqrt(P[state, state])
    if last >= 0:
        carry[:] = measurements[last]
        carry_time[0] = times[last]


class KalmanRunner:
    """A Kalman filter over a log in parts, its state carried from one to the next.

    ``run(times, rows, arrays, next_time)`` estimates one part into ``arrays`` (an
    :class:`~vestim.estimators.base.EstimateArrays`); parts in order give what the whole log gives at once, given the same
    ``initial`` (without one, from the first complete sample of the first part, as
    :class:`~vestim.estimators.smo.SmoRunner`).  ``batch`` is the filter's compiled batch
    function, ``arguments`` its cycle's arguments.
    """

    def __init__(self, batch, arguments, vehicle: Vehicle, tuning: KalmanTuning, initial=None, friction: FrictionAdaptation | None = None):
        self._batch = batch
        self._friction = FrictionTracker(friction, vehicle)
        self._arguments = arguments
        self._wheel_radius = vehicle.wheel_radius
        self._P0 = tuning.initial_covariance()
        self._P = self._P0.copy()
        self._x = None if initial is None else check_initial(initial)
        self._carry = np.zeros(MEASUREMENT_SIZE)
        self._carry_time = np.full(1, np.nan)

    def run(self, times, rows, arrays: EstimateArrays, next_time=math.nan):
        """Estimate one part into ``arrays`` (``next_time``, the next part's first time, is not needed by a Kalman filter)."""
        if self._x is None:
            self._x = default_initial(rows, self._wheel_radius)
        tracker = self._friction
        self._batch(
            self._arguments, tracker.settings, tracker.state, tracker.adapts, times, rows, self._x, self._P, self._P0, self._carry, self._carry_time,
            arrays.estimate, arrays.own_std, arrays.flags, arrays.mu, arrays.friction,
        )  # fmt: skip
        if not tracker.adapts:
            arrays.told(rows)


def run_kalman(name: str, batch, arguments, vehicle: Vehicle, times, measurements, tuning, initial=None, friction=None, uncertainty=None) -> EstimateResult:
    """A Kalman filter's batch API: validated inputs, the log as one part of a :class:`KalmanRunner`, the result (``std`` from ``uncertainty``, an UncertaintyModel)."""
    times, measurements, x, _ = batch_inputs(vehicle, times, measurements, initial)
    arrays = EstimateArrays.empty(times.shape[0])
    KalmanRunner(batch, arguments, vehicle, tuning, x, friction).run(times, measurements, arrays)
    UncertaintyTracker(vehicle, uncertainty).apply(times, measurements, arrays)
    return arrays.result(name, times)


class KalmanStreaming:
    """Shared ``step()`` of the EKF and UKF classes.

    Subclasses give ``cycle`` (their compiled cycle, a staticmethod), ``adaptive_cycle``
    (:func:`adaptive_cycle` of it, compiled, a staticmethod) and ``arguments`` (a staticmethod
    ``(params, tuning) -> the cycle's arguments``).  With ``friction`` the friction is adapted;
    ``uncertainty`` (an UncertaintyModel, default its defaults) is the error model of ``vx_std ... beta_std``.
    """

    cycle = None
    adaptive_cycle = None
    arguments = None

    def __init__(self, vehicle: Vehicle, tuning: KalmanTuning = DEFAULT_TUNING, initial=None, friction: FrictionAdaptation | None = None,
                 uncertainty: UncertaintyModel | None = None):  # fmt: skip
        if not isinstance(vehicle, Vehicle):
            raise TypeError("vehicle must be a vestim.Vehicle")
        self.vehicle = vehicle
        self._friction = FrictionTracker(friction, vehicle)
        self._told_previous = np.empty(MEASUREMENT_SIZE)
        self._told_current = np.empty(MEASUREMENT_SIZE)
        self.tuning = tuning
        self._params = kernel_parameters(vehicle)
        self._arguments = self.arguments(self._params, tuning)
        self._P0 = tuning.initial_covariance()
        self._P = self._P0.copy()
        self._unit = unit_scratch()
        self._initial = None if initial is None else check_initial(initial)
        self._x = None
        self._previous = None  # the last sample used
        self._time = float("nan")  # its time
        self._last_time = float("nan")  # the last sample's time, used or not
        self._uncertainty = UncertaintyTracker(vehicle, uncertainty)

    @property
    def covariance(self) -> np.ndarray:
        """The current state covariance (a copy)."""
        return self._P.copy()

    def step(self, sample: Sample) -> StateEstimate:
        """Predict from the previous sample used (its inputs held), update with ``sample``.

        A sample with a NaN or inf is not used (status ``skipped``): the estimate is held
        and the next good sample predicts over the gap.
        """
        row = sample.to_row()
        if not math.isfinite(sample.t):
            raise ValueError(f"sample time must be finite, got {sample.t}")
        if not math.isnan(self._last_time) and not sample.t > self._last_time:
            raise ValueError(f"sample time {sample.t} s is not after the previous one ({self._last_time} s)")
        self._last_time = sample.t
        flags = 0
        used = self._friction.used(row)
        if not plausible(row):
            flags = FLAG_SKIPPED
            self._friction.freeze()
            if self._x is None:  # nothing to hold yet: start from the defaults, with what is finite
                self._x = self._initial.copy() if self._initial is not None else np.zeros(ESTIMATE_SIZE)
                flags |= guard_estimate(self._x, np.nan_to_num(row), self.vehicle.wheel_radius)
        else:
            if self._previous is None:
                if self._x is None:
                    self._x = initial_from_measurement(row, self.vehicle.wheel_radius) if self._initial is None else self._initial.copy()
                dt, previous = 0.0, row
            else:
                dt, previous = sample.t - self._time, self._previous
            self._x, flags = self._cycle(previous, row, dt)
            self._previous = row
            self._time = sample.t
        std = self._uncertainty.step(sample.t, row, self._x, self._P)
        return StateEstimate(
            t=sample.t, vx=float(self._x[E_VX]), vy=float(self._x[E_VY]), yaw_rate=float(self._x[E_YAW_RATE]), status=flag_label(flags),
            mu=used, friction_status=FRICTION_LABELS[self._friction.status()], **std,
        )

    def _cycle(self, previous, current, dt):
        tracker = self._friction
        if tracker.adapts:
            return self.adaptive_cycle(
                self._arguments, tracker.settings, tracker.state, self._x, self._P, self._P0, previous, current, dt, self._unit, self._told_previous, self._told_current
            )
        return self.cycle(self._arguments, self._x, self._P, self._P0, previous, current, dt, self._unit)


def kalman_export_plan(cycle, arguments_of, names, vehicle: Vehicle, tuning: KalmanTuning) -> ExportPlan:
    """A Kalman filter's :class:`~vestim.estimators.export_plan.ExportPlan`: its cycle and the cycle's arguments.

    ``arguments_of(params, tuning)`` gives the filter's arguments tuple, its workspace last;
    ``names`` the C names of the others, each ``(name, field names of a plain tuple or None)``.
    """
    arguments = arguments_of(kernel_parameters(vehicle), tuning)
    group = tuple(Parameter(name, value, fields) for value, (name, fields) in zip(arguments[:-1], names)) + (State("work", arguments[-1]),)
    P0 = tuning.initial_covariance()
    cycle_arguments = (Group(group), State("x", np.zeros(ESTIMATE_SIZE)), State("P", P0), Parameter("P0", P0), PREVIOUS, CURRENT, STEP,
                       State("unit", np.zeros(UNIT_SIZE)))  # fmt: skip
    return ExportPlan("predict-update", cycle, cycle_arguments, starts_as=(("P", "P0"),), covariance="P")
