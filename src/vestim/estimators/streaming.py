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

from vestim.estimators.base import EstimateResult, Sample, StateEstimate, batch_inputs, check_initial, default_initial, initial_from_measurement
from vestim.estimators.export_plan import CURRENT, PREVIOUS, STEP, ExportPlan, Group, Parameter, State
from vestim.estimators.guard import FLAG_RESET, FLAG_SKIPPED, flag_label, guard_estimate, plausible, status_labels
from vestim.estimators.tuning import DEFAULT_TUNING, KalmanTuning
from vestim.layout import E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, MEASUREMENT_SIZE
from vestim.physics.model import UNIT_SIZE, WHEEL_RADIUS, kernel_parameters, unit_scratch
from vestim.physics.params import Vehicle


@njit(cache=True)
def guard_kalman(x, P, P0, measurement, vehicle):
    """The state rules of :mod:`vestim.estimators.guard` after a Kalman cycle; a reset state restarts ``P`` too."""
    flags = guard_estimate(x, measurement, vehicle[WHEEL_RADIUS])
    if flags & FLAG_RESET:
        P[:, :] = P0
    return flags


@njit(inline="always")
def kalman_batch(cycle, arguments, times, measurements, x, P, P0, carry, carry_time, out, flags):
    """Estimates at every sample into ``out`` (n, 3) and the guard's flags, ``cycle`` once per usable sample.

    A log may come in chunks: ``carry`` (MEASUREMENT_SIZE,) and ``carry_time`` (1,) hold the
    last sample used before this chunk and its time (NaN: none yet), and are updated at the end,
    so that a log in chunks gives what it gives whole.  Inlined into each filter's compiled batch
    function, which names its ``cycle``: numba caches that function (a compiled function that
    takes another as an argument is compiled again in every process).  A sample that is not
    plausible is not used: the estimate and covariance are held and the next usable sample
    predicts over the gap.
    """
    unit = unit_scratch()
    last = -1  # the last sample of this chunk used: its inputs drive the prediction to the next one
    for k in range(times.shape[0]):
        if not plausible(measurements[k]):
            flags[k] = FLAG_SKIPPED  # not used: the estimate and covariance are held
        else:
            if last >= 0:
                dt, previous = times[k] - times[last], measurements[last]
            elif math.isnan(carry_time[0]):
                dt, previous = 0.0, measurements[k]  # the first sample used: no prediction
            else:
                dt, previous = times[k] - carry_time[0], carry
            x, flags[k] = cycle(arguments, x, P, P0, previous, measurements[k], dt, unit)
            last = k
        out[k] = x
    if last >= 0:
        carry[:] = measurements[last]
        carry_time[0] = times[last]


class KalmanRunner:
    """A Kalman filter over a log in chunks, its state carried from one to the next.

    ``run(times, rows, out, flags, next_time)`` estimates one chunk into ``out`` (n, 3) and
    ``flags`` (n,); chunks in order give what the whole log gives at once, given the same
    ``initial`` (without one, from the first complete sample of the first chunk, as
    :class:`~vestim.estimators.smo.SmoRunner`).  ``batch`` is the filter's compiled batch
    function, ``arguments`` its cycle's arguments.
    """

    def __init__(self, batch, arguments, vehicle: Vehicle, tuning: KalmanTuning, initial=None):
        self._batch = batch
        self._arguments = arguments
        self._wheel_radius = vehicle.wheel_radius
        self._P0 = tuning.initial_covariance()
        self._P = self._P0.copy()
        self._x = None if initial is None else check_initial(initial)
        self._carry = np.zeros(MEASUREMENT_SIZE)
        self._carry_time = np.full(1, np.nan)

    def run(self, times, rows, out, flags, next_time=math.nan):
        """Estimate one chunk (``next_time``, the next chunk's first time, is not needed by a Kalman filter)."""
        if self._x is None:
            self._x = default_initial(rows, self._wheel_radius)
        self._batch(self._arguments, times, rows, self._x, self._P, self._P0, self._carry, self._carry_time, out, flags)


def run_kalman(name: str, batch, arguments, vehicle: Vehicle, times, measurements, tuning, initial=None) -> EstimateResult:
    """A Kalman filter's batch API: validated inputs, the log as one chunk of a :class:`KalmanRunner`, the result."""
    times, measurements, x, out = batch_inputs(vehicle, times, measurements, initial)
    flags = np.zeros(times.shape[0], dtype=np.uint8)
    KalmanRunner(batch, arguments, vehicle, tuning, x).run(times, measurements, out, flags)
    return EstimateResult(estimator=name, t=times, vx=out[:, E_VX], vy=out[:, E_VY], yaw_rate=out[:, E_YAW_RATE], status=status_labels(flags))


class KalmanStreaming:
    """Shared ``step()`` of the EKF and UKF classes.

    Subclasses give ``cycle`` (their compiled cycle, a staticmethod) and ``arguments``
    (a staticmethod ``(params, tuning) -> the cycle's arguments``).
    """

    cycle = None
    arguments = None

    def __init__(self, vehicle: Vehicle, tuning: KalmanTuning = DEFAULT_TUNING, initial=None):
        if not isinstance(vehicle, Vehicle):
            raise TypeError("vehicle must be a vestim.Vehicle")
        self.vehicle = vehicle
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
        if not plausible(row):
            flags = FLAG_SKIPPED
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
        return StateEstimate(t=sample.t, vx=float(self._x[E_VX]), vy=float(self._x[E_VY]), yaw_rate=float(self._x[E_YAW_RATE]), status=flag_label(flags))

    def _cycle(self, previous, current, dt):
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
    return ExportPlan("predict-update", cycle, cycle_arguments, starts_as=(("P", "P0"),))
