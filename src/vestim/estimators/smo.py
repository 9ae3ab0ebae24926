"""The paper's sliding mode observer over a log and for streaming use (the equations: :mod:`vestim.estimators.smo_equations`).

With a :class:`~vestim.physics.adaptation.FrictionAdaptation` (``friction=``, ``--friction
estimate``) the observer adapts the friction it uses (:mod:`vestim.estimators.friction`);
without one it uses the friction it is told, as the paper does (Assumption 2).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateArrays, EstimateResult, Sample, StateEstimate, batch_inputs, check_initial, default_initial, initial_from_measurement
from vestim.estimators.export_plan import PREVIOUS, STEP, ExportPlan, Parameter, State
from vestim.estimators.friction import (
    F_SCALE,
    F_STATUS,
    FRICTION_LABELS,
    FrictionTracker,
)
from vestim.estimators.guard import FLAG_SKIPPED, all_finite, flag_label, guard_estimate, guard_state, plausible
from vestim.estimators.search import SMO_SEARCH
from vestim.estimators.registry import Estimator, register
from vestim.estimators.uncertainty import UncertaintyTracker
from vestim.estimators.smo_equations import adaptive_smo_update, gains_array, guarded_adaptive_smo_step, guarded_smo_step, smo_update
from vestim.layout import E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, M_MU, MEASUREMENT_SIZE, WHEEL_COUNT
from vestim.physics.adaptation import FrictionAdaptation
from vestim.physics.model import UNIT_SIZE, WHEEL_RADIUS, kernel_parameters, unit_scratch
from vestim.physics.params import DEFAULT_GAINS, ObserverGains, Vehicle
from vestim.physics.uncertainty import UncertaintyModel

#: The name the SMO is registered under.
NAME = "smo"


@njit(cache=True, error_model="numpy")
def _smo_batch(vehicle, tyre, gains, times, measurements, estimate, out, flags, next_time):
    """The observer with the friction it is told: :func:`_smo_loop` without the adaptation.

    Its own compiled loop (the adaptive one has a branch and more live values per sample:
    10 ns a sample).  The friction arguments are never read with ``adapt`` false: ``gains``
    and the outputs stand in for them.
    """
    _smo_loop(vehicle, tyre, gains, gains, gains, False, times, measurements, estimate, out, flags, out, flags, next_time)


@njit(cache=True, error_model="numpy")
def _adaptive_smo_batch(vehicle, tyre, gains, settings, friction, times, measurements, estimate, out, flags, mu_out, friction_out, next_time):
    """The observer with the friction adapted: :func:`_smo_loop` with the adaptation."""
    _smo_loop(vehicle, tyre, gains, settings, friction, True, times, measurements, estimate, out, flags, mu_out, friction_out, next_time)


@njit(error_model="numpy", inline="always")
def _smo_loop(vehicle, tyre, gains, settings, friction, adapt, times, measurements, estimate, out, flags, mu_out, friction_out, next_time):
    """Estimates at every sample time into ``out`` (n, 3), ``estimate`` (and ``friction``) advanced in place.

    Sample k's step is ``t[k+1] - t[k]``; the last sample's step goes to ``next_time``
    (the first time of the next part of a long log), or is not taken if it is NaN.
    ``flags[k]`` receives what the guard did with sample k (:mod:`vestim.estimators.guard`),
    with ``adapt``, ``mu_out[k]`` the friction used with sample k (``theta mu_i``) and
    ``friction_out[k]`` the friction status of the step that led to the estimate at k.
    The estimate is carried from sample to sample as three numbers (in registers).
    """
    unit = unit_scratch()
    count = times.shape[0]
    vx_hat, vy_hat, yaw_rate_hat = estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE]
    # only the state passed in can be non-finite: every guarded step leaves it finite
    start_flags = 0
    if count > 0 and not all_finite(estimate):
        vx_hat, vy_hat, yaw_rate_hat, start_flags = guard_state(vx_hat, vy_hat, yaw_rate_hat, measurements[0], vehicle[WHEEL_RADIUS])
    for k in range(count):
        out[k, E_VX] = vx_hat
        out[k, E_VY] = vy_hat
        out[k, E_YAW_RATE] = yaw_rate_hat
        if adapt:  # else the runner copies the told friction (EstimateArrays.told)
            for wheel in range(WHEEL_COUNT):
                mu_out[k, wheel] = friction[F_SCALE] * measurements[k, M_MU + wheel]
            friction_out[k] = int(friction[F_STATUS])
        following = times[k + 1] if k + 1 < count else next_time
        if math.isnan(following):
            step_flags = 0 if plausible(measurements[k]) else FLAG_SKIPPED
        elif adapt:
            vx_hat, vy_hat, yaw_rate_hat, step_flags = guarded_adaptive_smo_step(
                vehicle, tyre, gains, settings, friction, vx_hat, vy_hat, yaw_rate_hat, measurements[k], following - times[k], unit
            )
        else:
            vx_hat, vy_hat, yaw_rate_hat, step_flags = guarded_smo_step(
                vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurements[k], following - times[k], unit
            )
        flags[k] = step_flags | (start_flags if k == 0 else 0)
    estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE] = vx_hat, vy_hat, yaw_rate_hat


def run_smo(
    vehicle: Vehicle,
    times: np.ndarray,
    measurements: np.ndarray,
    gains: ObserverGains = DEFAULT_GAINS,
    initial=None,
    friction: FrictionAdaptation | None = None,
    uncertainty: UncertaintyModel | None = None,
) -> EstimateResult:
    """Run the observer over a whole log.

    Parameters
    ----------
    vehicle : Vehicle
        The observer's vehicle.
    times : float64[n]
        Sample times [s], strictly increasing (irregular steps allowed).
    measurements : float64[n, MEASUREMENT_SIZE]
        One row per sample in the layout of :mod:`vestim.estimators.base`.
    gains : ObserverGains
    initial : (vx, vy, yaw_rate), optional
        Initial estimate; by default from the first sample (mean wheel speed, 0, measured r).
    friction : FrictionAdaptation, optional
        Adapt the friction online with these settings; by default the rows' friction is used.
    uncertainty : UncertaintyModel, optional
        The error model of ``std`` (:mod:`vestim.estimators.uncertainty`); by default its defaults.

    Returns
    -------
    EstimateResult
        The estimate at each sample time, before that sample is used; ``status[k]`` says
        what the guard did with sample k (:mod:`vestim.estimators.guard`); ``mu`` and
        ``friction`` the friction used and its status; ``std`` the standard deviations of vx, vy, yaw rate, sideslip.
    """
    times, measurements, start, _ = batch_inputs(vehicle, times, measurements, initial)
    arrays = EstimateArrays.empty(times.shape[0])
    SmoRunner(vehicle, gains, start, friction).run(times, measurements, arrays)
    UncertaintyTracker(vehicle, uncertainty).apply(times, measurements, arrays)
    return arrays.result(NAME, times)


class SmoRunner:
    """The observer over a log in parts, its estimate (and friction) carried from one to the next.

    ``run(times, rows, arrays, next_time)`` estimates one part into ``arrays`` (an
    :class:`~vestim.estimators.base.EstimateArrays`); ``next_time`` is the first time of the
    next part (NaN after the last), the step of the part's last sample.  Parts in order
    give what the whole log gives at once, given the same ``initial``: without one, the
    estimate starts from the first sample of the first part that has no NaN or inf (from
    zeros if it has none), where the whole log's batch API looks at the whole log.
    """

    def __init__(self, vehicle: Vehicle, gains: ObserverGains = DEFAULT_GAINS, initial=None, friction: FrictionAdaptation | None = None):
        self._params = kernel_parameters(vehicle)
        self._gains = gains_array(gains)
        self._wheel_radius = vehicle.wheel_radius
        self._estimate = None if initial is None else check_initial(initial)
        self._friction = FrictionTracker(friction, vehicle)

    def run(self, times, rows, arrays: EstimateArrays, next_time=math.nan):
        if self._estimate is None:
            self._estimate = default_initial(rows, self._wheel_radius)
        tracker = self._friction
        if tracker.adapts:
            _adaptive_smo_batch(
                self._params.vehicle, self._params.tyre, self._gains, tracker.settings, tracker.state, times, rows, self._estimate,
                arrays.estimate, arrays.flags, arrays.mu, arrays.friction, next_time,
            )  # fmt: skip
        else:
            _smo_batch(self._params.vehicle, self._params.tyre, self._gains, times, rows, self._estimate, arrays.estimate, arrays.flags, next_time)
            arrays.told(rows)
        arrays.own_std[:] = np.nan  # no covariance: the error model alone (vestim.estimators.uncertainty)


class SlidingModeObserver:
    """The paper's observer for streaming use, one sample at a time.

    With ``friction`` (a :class:`~vestim.physics.adaptation.FrictionAdaptation`) it adapts the
    friction it uses (``StateEstimate.mu``, ``friction_status``), else it uses each sample's.
    ``uncertainty`` (an :class:`~vestim.physics.uncertainty.UncertaintyModel`, default its
    defaults) is the error model of the estimate's ``vx_std ... beta_std``.

    Examples
    --------
    >>> from vestim import default_vehicle
    >>> from vestim.estimators import Sample, SlidingModeObserver
    >>> observer = SlidingModeObserver(default_vehicle())
    >>> sample = Sample(t=0.0, ax=0.0, ay=0.0, yaw_rate=0.0, omega_fl=80.0, omega_fr=80.0,
    ...                 omega_rl=80.0, omega_rr=80.0, steer=0.0)
    >>> round(observer.step(sample).vx, 3)
    24.8
    """

    def __init__(self, vehicle: Vehicle, gains: ObserverGains = DEFAULT_GAINS, initial=None, friction: FrictionAdaptation | None = None,
                 uncertainty: UncertaintyModel | None = None):  # fmt: skip
        if not isinstance(vehicle, Vehicle):
            raise TypeError("vehicle must be a vestim.Vehicle")
        if not isinstance(gains, ObserverGains):
            raise TypeError("gains must be a vestim.ObserverGains")
        self.vehicle = vehicle
        self.gains = gains
        self._params = kernel_parameters(vehicle)
        self._gains = gains_array(gains)
        self._unit = unit_scratch()
        self._friction = FrictionTracker(friction, vehicle)
        self._initial = None if initial is None else check_initial(initial)
        self._estimate = None  # set by the first sample
        self._held = np.empty(MEASUREMENT_SIZE)
        self._held_finite = True
        self._time = float("nan")
        self._uncertainty = UncertaintyTracker(vehicle, uncertainty)

    def step(self, sample: Sample) -> StateEstimate:
        """Take one sample; return the estimate at ``sample.t``.

        The estimate is advanced from the previous sample's time with the previous
        sample's measurements held (zero-order hold), then ``sample`` is held.
        """
        row = sample.to_row()
        if not math.isfinite(sample.t):
            raise ValueError(f"sample time must be finite, got {sample.t}")
        flags = 0
        if self._estimate is None:
            if self._initial is not None:
                self._estimate = self._initial.copy()
            else:
                self._estimate = initial_from_measurement(row, self.vehicle.wheel_radius)
                flags = guard_estimate(self._estimate, row, self.vehicle.wheel_radius)
        else:
            dt = sample.t - self._time
            if not dt > 0.0:
                raise ValueError(f"sample time {sample.t} s is not after the previous one ({self._time} s)")
            params, tracker = self._params, self._friction
            if not self._held_finite:  # the previous sample is not used: the estimate is held
                tracker.freeze()
            elif tracker.adapts:
                flags = adaptive_smo_update(
                    params.vehicle, params.tyre, self._gains, tracker.settings, tracker.state, self._estimate, self._held, dt, self._unit
                )
            else:
                flags = smo_update(params.vehicle, params.tyre, self._gains, self._estimate, self._held, dt, self._unit)
        self._held[:] = row
        self._held_finite = plausible(row)
        if not self._held_finite:
            flags |= FLAG_SKIPPED
        self._time = sample.t
        std = self._uncertainty.step(sample.t, row, self._estimate)
        return StateEstimate(
            t=sample.t, vx=float(self._estimate[E_VX]), vy=float(self._estimate[E_VY]), yaw_rate=float(self._estimate[E_YAW_RATE]),
            status=flag_label(flags), mu=self._friction.used(row), friction_status=FRICTION_LABELS[self._friction.status()], **std,
        )


def export_plan(vehicle: Vehicle, gains: ObserverGains) -> ExportPlan:
    """What the exported C of the observer is made of: :func:`~vestim.estimators.smo_equations.smo_update` and its arguments."""
    params = kernel_parameters(vehicle)
    arguments = (
        Parameter("vehicle", params.vehicle), Parameter("tyre", params.tyre), Parameter("gains", gains_array(gains)),
        State("x", np.zeros(ESTIMATE_SIZE)), PREVIOUS, STEP, State("unit", np.zeros(UNIT_SIZE)),
    )  # fmt: skip
    return ExportPlan("hold-then-step", smo_update, arguments)


register(Estimator(
    name=NAME,
    summary="the paper's sliding mode observer (eqs 42-44), gains from the vehicle file's [observer] table",
    role="estimator",
    batch=run_smo,
    defaults=DEFAULT_GAINS,
    streaming=SlidingModeObserver,
    runner=SmoRunner,
    export=export_plan,
    adapts_friction=True,
    has_uncertainty=True,
    search=SMO_SEARCH,
))  # fmt: skip
