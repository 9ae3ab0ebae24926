"""The sliding mode observer of Ben Moussa & Bakhti (2024), eqs 42-44 with eq 50.

Reads top to bottom like the paper.  With the measured yaw rate ``r`` in the coupling
terms, the approximate sign ``sat(x, eta) = x / (|x| + eta)`` (eq 50) and the force
resultants ``F_x = m a_x``, ``F_y = m a_y`` (eqs 36-37)::

    d vx_hat/dt = vy_hat r + a_x - k_vx sat(F_x - F_x_hat, eta_force)       (42)
    d vy_hat/dt = -vx_hat r + a_y - k_vy sat(F_y - F_y_hat, eta_force)      (43)
    d r_hat/dt  = M_z_hat / I_z + k_r sat(r - r_hat, eta_yaw)              (44)

``F_x_hat, F_y_hat, M_z_hat`` come from the one model (:mod:`vestim.physics.model`) evaluated
at the estimate ``(vx_hat, vy_hat, r_hat)``, the measured wheel speeds and steering,
the road friction known to the observer (Assumption 2) and normal loads from the
measured accelerations.  The observer's vehicle parameters are its own (they may
differ from the truth's).  Integration is explicit Euler with each sample's own step,
the measurements held between samples (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.estimators.base import EstimateResult, Sample, StateEstimate, batch_inputs, check_initial, default_initial, initial_from_measurement
from vestim.estimators.guard import (
    FLAG_SKIPPED,
    all_finite,
    flag_label,
    guard_estimate,
    guard_state,
    plausible,
    status_labels,
)
from vestim.estimators.export_plan import PREVIOUS, STEP, ExportPlan, Parameter, State
from vestim.estimators.registry import Estimator, register
from vestim.layout import E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE
from vestim.physics.model import (
    MASS,
    UNIT_SIZE,
    WHEEL_RADIUS,
    YAW_INERTIA,
    kernel_parameters,
    resultant_forces,
    unit_forces,
    unit_scratch,
)
from vestim.physics.params import DEFAULT_GAINS, ObserverGains, Vehicle

#: The name the SMO is registered under.
NAME = "smo"

# --- layout of the gains array ---
G_K_VX = 0  # m/s^2
G_K_VY = 1  # m/s^2
G_K_R = 2  # rad/s^2
G_ETA_FORCE = 3  # N
G_ETA_YAW = 4  # rad/s
GAINS_SIZE = 5


def gains_array(gains: ObserverGains) -> np.ndarray:
    """Observer gains in the kernel's layout."""
    return np.array([gains.k_vx, gains.k_vy, gains.k_r, gains.eta_force, gains.eta_yaw])


@njit(cache=True, error_model="numpy", forceinline=True)
def approximate_sign(value, boundary_layer):
    """``x / (|x| + eta)`` (eq 50)."""
    return value / (abs(value) + boundary_layer)


@njit(cache=True, error_model="numpy", inline="always")
def estimated_forces_at(vehicle, tyre, vx_hat, vy_hat, yaw_rate_hat, measurement, unit):
    """The model's ``(F_x_hat, F_y_hat, M_z_hat)`` at an estimate, loads from the measured accelerations.

    Evaluated at ``(vx_hat, vy_hat, r_hat)`` [m/s, m/s, rad/s] with the measured wheel
    speeds, steering and friction; ``unit`` is float64[UNIT_SIZE] scratch
    (:func:`vestim.physics.model.unit_scratch`), left holding the unit forces of this evaluation.
    Inlined into its callers, like the model kernels (see :mod:`vestim.physics.model`), and so are
    :func:`smo_rates` and :func:`smo_step`: a call that passes arrays costs reference
    counting (atomic increments) and keeps the model's wheel loop from being inlined.
    """
    unit_forces(
        vehicle, tyre, vx_hat, vy_hat, yaw_rate_hat,
        measurement[M_OMEGA : M_OMEGA + 4], measurement[M_STEER], measurement[M_MU : M_MU + 4], unit,
    )
    return resultant_forces(vehicle, unit, measurement[M_AX], measurement[M_AY])


@njit(cache=True, error_model="numpy", inline="always")
def estimated_forces(vehicle, tyre, estimate, measurement, unit):
    """:func:`estimated_forces_at` the estimate array ``(vx_hat, vy_hat, r_hat)``."""
    return estimated_forces_at(vehicle, tyre, estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE], measurement, unit)


@njit(cache=True, error_model="numpy", inline="always")
def smo_rates(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, unit):
    """Right-hand side of eqs 42-44: ``(d vx_hat/dt, d vy_hat/dt, d r_hat/dt)``.

    Parameters
    ----------
    vehicle, tyre : the observer's kernel arrays (:func:`vestim.physics.model.kernel_parameters`)
    gains : float64[GAINS_SIZE]
    vx_hat, vy_hat, yaw_rate_hat : float
        The estimate [m/s, m/s, rad/s].
    measurement : float64[MEASUREMENT_SIZE]
    unit : float64[UNIT_SIZE]
        Scratch space (:func:`vestim.physics.model.unit_scratch`).
    """
    ax = measurement[M_AX]
    ay = measurement[M_AY]
    yaw_rate = measurement[M_YAW_RATE]
    force_x_hat, force_y_hat, moment_z_hat = estimated_forces_at(vehicle, tyre, vx_hat, vy_hat, yaw_rate_hat, measurement, unit)
    force_x = vehicle[MASS] * ax  # eq 36
    force_y = vehicle[MASS] * ay  # eq 37
    rate_vx = vy_hat * yaw_rate + ax - gains[G_K_VX] * approximate_sign(force_x - force_x_hat, gains[G_ETA_FORCE])  # 42
    rate_vy = -vx_hat * yaw_rate + ay - gains[G_K_VY] * approximate_sign(force_y - force_y_hat, gains[G_ETA_FORCE])  # 43
    rate_r = moment_z_hat / vehicle[YAW_INERTIA] + gains[G_K_R] * approximate_sign(yaw_rate - yaw_rate_hat, gains[G_ETA_YAW])  # 44
    return rate_vx, rate_vy, rate_r


@njit(cache=True, error_model="numpy", inline="always")
def smo_step(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit):
    """One explicit Euler step of ``dt`` [s]: the estimate in, the estimate ``(vx_hat, vy_hat, r_hat)`` out.

    State in, state out (three numbers, not an array): a compiled loop over samples keeps
    the estimate in registers instead of storing and loading it at every sample.
    """
    rate_vx, rate_vy, rate_r = smo_rates(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, unit)
    return vx_hat + dt * rate_vx, vy_hat + dt * rate_vy, yaw_rate_hat + dt * rate_r


@njit(cache=True, error_model="numpy", inline="always")
def guarded_smo_step(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit):
    """:func:`smo_step` within the rules of :mod:`vestim.estimators.guard`: returns ``(vx_hat, vy_hat, r_hat, flags)``.

    A measurement with a NaN or inf is not used (the estimate is held, ``FLAG_SKIPPED``);
    after the step a non-finite estimate restarts from the measurement and the estimate is
    clamped to its bounds (:func:`~vestim.estimators.guard.guard_state`).

    The rates are evaluated whatever the measurement (the arithmetic follows IEEE rules,
    a bad row gives NaN, never an exception) and used only if it is plausible: with the
    model evaluation outside the branch, numba keeps no reference counting in the step.
    """
    vx_next, vy_next, yaw_rate_next = smo_step(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit)
    if not plausible(measurement):
        return vx_hat, vy_hat, yaw_rate_hat, FLAG_SKIPPED
    return guard_state(vx_next, vy_next, yaw_rate_next, measurement, vehicle[WHEEL_RADIUS])


@njit(cache=True, error_model="numpy")
def smo_update(vehicle, tyre, gains, estimate, measurement, dt, unit):
    """:func:`guarded_smo_step` on the estimate array ``(vx_hat, vy_hat, r_hat)``, in place; returns the flags.

    The streaming step's kernel (:class:`SlidingModeObserver`), and the one the exported C
    calls (:mod:`vestim.deploy`).
    """
    estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE], flags = guarded_smo_step(
        vehicle, tyre, gains, estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE], measurement, dt, unit
    )
    return flags


@njit(cache=True, error_model="numpy")
def _smo_batch(vehicle, tyre, gains, times, measurements, estimate, out, flags, next_time):
    """Estimates at every sample time into ``out`` (n, 3), ``estimate`` advanced in place.

    Sample k's step is ``t[k+1] - t[k]``; the last sample's step goes to ``next_time``
    (the first time of the next chunk of a long log), or is not taken if it is NaN.
    ``flags[k]`` receives what the guard did with sample k (:mod:`vestim.estimators.guard`).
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
        following = times[k + 1] if k + 1 < count else next_time
        if not math.isnan(following):
            vx_hat, vy_hat, yaw_rate_hat, step_flags = guarded_smo_step(
                vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurements[k], following - times[k], unit
            )
        else:
            step_flags = 0 if plausible(measurements[k]) else FLAG_SKIPPED
        flags[k] = step_flags | (start_flags if k == 0 else 0)
    estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE] = vx_hat, vy_hat, yaw_rate_hat


def run_smo(
    vehicle: Vehicle,
    times: np.ndarray,
    measurements: np.ndarray,
    gains: ObserverGains = DEFAULT_GAINS,
    initial=None,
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

    Returns
    -------
    EstimateResult
        The estimate at each sample time, before that sample is used; ``status[k]`` says
        what the guard did with sample k (:mod:`vestim.estimators.guard`).
    """
    times, measurements, start, out = batch_inputs(vehicle, times, measurements, initial)
    flags = np.zeros(times.shape[0], dtype=np.uint8)
    SmoRunner(vehicle, gains, start).run(times, measurements, out, flags)
    return EstimateResult(
        estimator=NAME, t=times, vx=out[:, E_VX], vy=out[:, E_VY], yaw_rate=out[:, E_YAW_RATE], status=status_labels(flags)
    )


class SmoRunner:
    """The observer over a log in chunks, its estimate carried from one to the next.

    ``run(times, rows, out, flags, next_time)`` estimates one chunk into ``out`` (n, 3) and
    ``flags`` (n,); ``next_time`` is the first time of the next chunk (NaN after the last), the
    step of the chunk's last sample.  Chunks in order give what the whole log gives at once,
    given the same ``initial``: without one, the estimate starts from the first sample of the
    first chunk that has no NaN or inf (from zeros if it has none), where the whole log's batch
    API looks at the whole log.
    """

    def __init__(self, vehicle: Vehicle, gains: ObserverGains = DEFAULT_GAINS, initial=None):
        self._params = kernel_parameters(vehicle)
        self._gains = gains_array(gains)
        self._wheel_radius = vehicle.wheel_radius
        self._estimate = None if initial is None else check_initial(initial)

    def run(self, times, rows, out, flags, next_time=math.nan):
        if self._estimate is None:
            self._estimate = default_initial(rows, self._wheel_radius)
        _smo_batch(self._params.vehicle, self._params.tyre, self._gains, times, rows, self._estimate, out, flags, next_time)


class SlidingModeObserver:
    """The paper's observer for streaming use, one sample at a time.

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

    def __init__(self, vehicle: Vehicle, gains: ObserverGains = DEFAULT_GAINS, initial=None):
        if not isinstance(vehicle, Vehicle):
            raise TypeError("vehicle must be a vestim.Vehicle")
        if not isinstance(gains, ObserverGains):
            raise TypeError("gains must be a vestim.ObserverGains")
        self.vehicle = vehicle
        self.gains = gains
        self._params = kernel_parameters(vehicle)
        self._gains = gains_array(gains)
        self._unit = unit_scratch()
        self._initial = None if initial is None else check_initial(initial)
        self._estimate = None  # set by the first sample
        self._held = np.empty(MEASUREMENT_SIZE)
        self._held_finite = True
        self._time = float("nan")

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
            params = self._params
            if self._held_finite:  # else the previous sample is not used: the estimate is held
                flags = smo_update(params.vehicle, params.tyre, self._gains, self._estimate, self._held, dt, self._unit)
        self._held[:] = row
        self._held_finite = plausible(row)
        if not self._held_finite:
            flags |= FLAG_SKIPPED
        self._time = sample.t
        return StateEstimate(
            t=sample.t, vx=float(self._estimate[E_VX]), vy=float(self._estimate[E_VY]), yaw_rate=float(self._estimate[E_YAW_RATE]),
            status=flag_label(flags),
        )


def export_plan(vehicle: Vehicle, gains: ObserverGains) -> ExportPlan:
    """What the exported C of the observer is made of: :func:`smo_update` and its arguments."""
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
))  # fmt: skip
