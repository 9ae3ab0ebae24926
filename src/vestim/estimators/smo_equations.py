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

**The sample period.**  Inside its boundary layer a correction is linear, ``k e / eta``, and one
explicit step of ``dt`` removes ``dt k J / eta`` of the channel's error (``J``: how much the
compared quantity moves with the state, 1 for the yaw rate, the axles' slip or cornering
stiffness over the speed for the forces).  Above 1 a step overshoots; above 2 the discrete
observer limit-cycles at the sample rate, whatever the continuous analysis says (eqs 45-49 are
in continuous time).  So each layer is at least ``dt k J / STEP_SHARE`` for the step it is
used in (:func:`rate_boundary_layers`): at the paper's 1 kHz the given layers stand; at 100 Hz
they widen, and the observer corrects ``STEP_SHARE`` of an error per sample instead of
chattering (docs/generalization.md).

With ``--friction estimate`` the friction the observer uses is ``theta mu_i``, ``theta``
adapted at every step from the same model evaluation (:func:`guarded_adaptive_smo_step`,
:mod:`vestim.estimators.friction`).  The batch loop, the runner over a log in parts, the
streaming class and the registration are in :mod:`vestim.estimators.smo`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.friction import F_SCALE, F_STATUS, FRICTION_FROZEN, adapt_friction, restart_friction
from vestim.estimators.guard import FLAG_RESET, FLAG_SKIPPED, guard_state, plausible
from vestim.layout import E_VX, E_VY, E_YAW_RATE, M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE, WHEEL_COUNT
from vestim.physics.model import (
    LAT_B, LAT_C, LAT_D, LOAD_STATIC, LONG_B, LONG_C, LONG_D, LOW_SPEED_FLOOR, MASS, WHEEL_RADIUS, YAW_INERTIA, kernel_parameters, resultant_forces,
    unit_forces,
)  # fmt: skip
from vestim.physics.params import ObserverGains

# --- layout of the gains array: the fields of ObserverGains in order (gains_array), with their units ---
GAIN_LAYOUT = (("k_vx", 1, "m/s^2"), ("k_vy", 1, "m/s^2"), ("k_r", 1, "rad/s^2"), ("eta_force", 1, "N"), ("eta_yaw", 1, "rad/s"))
G_K_VX, G_K_VY, G_K_R, G_ETA_FORCE, G_ETA_YAW = range(len(GAIN_LAYOUT))
GAINS_SIZE = len(GAIN_LAYOUT)
#: The largest share of a channel's error one sample's correction may remove (see the module's
#: docstring): below 1 a step cannot overshoot.  At 0.5 the paper's layers (400 N, 0.01 rad/s
#: with k_r = 5) are exactly wide enough at 1 kHz.
STEP_SHARE = 0.5
#: The share of an error above which a step's correction limit-cycles (module docstring), and the
#: speed [m/s] :func:`limit_cycle_warning` judges the force channels at.
LIMIT_CYCLE_SHARE = 2.0
LIMIT_CYCLE_SPEED = 10.0


def limit_cycle_warning(vehicle, gains: ObserverGains, rate: float, where: str) -> str | None:
    """One line if ``gains`` (a vehicle file's ``[observer]``) would limit-cycle at ``rate`` [Hz], else None.

    A channel limit-cycles where one step removes more than :data:`LIMIT_CYCLE_SHARE` of its
    error (``dt k J / eta > 2``); the yaw channel's ``J`` is 1, the force channels' the axles'
    stiffness over :data:`LIMIT_CYCLE_SPEED`.  The observer does not: it widens the layer per
    step (:func:`rate_boundary_layers`), and the line says so.
    """
    if not rate > 0:
        return None
    parameters = kernel_parameters(vehicle)
    row = np.zeros(MEASUREMENT_SIZE)
    row[M_MU : M_MU + WHEEL_COUNT] = vehicle.nominal_mu
    bare = gains_array(gains)
    bare[G_ETA_FORCE] = bare[G_ETA_YAW] = 0.0  # the layers' own terms alone: dt k J / STEP_SHARE
    widened = rate_boundary_layers(parameters.vehicle, parameters.tyre, bare, LIMIT_CYCLE_SPEED, row, 1.0 / rate)
    speed = f" at {LIMIT_CYCLE_SPEED:g} m/s"
    channels = (
        ("eta_yaw", gains.eta_yaw, "k_r", gains.k_r, widened[2], "rad/s", ""),
        ("eta_force", gains.eta_force, "k_vx", gains.k_vx, widened[0], "N", speed),
        ("eta_force", gains.eta_force, "k_vy", gains.k_vy, widened[1], "N", speed),
    )
    for name, layer, gain_name, gain, wide, unit, at in channels:
        needed = wide * STEP_SHARE / LIMIT_CYCLE_SHARE
        if layer < needed:
            return (
                f"{where}: [observer] {name} = {layer:g} {unit} with {gain_name} = {gain:g} would limit-cycle at the log's {rate:.4g} Hz{at} "
                f"(it needs {name} >= {needed:.3g}); the observer widens it to {wide:.3g} per step (docs/generalization.md)"
            )
    return None


def gains_array(gains: ObserverGains) -> np.ndarray:
    """Observer gains in the kernel's layout (:data:`GAIN_LAYOUT`)."""
    return np.array([getattr(gains, name) for name, _, _ in GAIN_LAYOUT])


@njit(cache=True, error_model="numpy", forceinline=True)
def approximate_sign(value, boundary_layer):
    """``x / (|x| + eta)`` (eq 50)."""
    return value / (abs(value) + boundary_layer)


@njit(cache=True, error_model="numpy", inline="always")
def rate_boundary_layers(vehicle, tyre, gains, vx_hat, measurement, dt):
    """The boundary layers ``(eta_x, eta_y, eta_yaw)`` [N, N, rad/s] of a step of ``dt`` [s] (module docstring).

    Each is the gains' own or ``dt k J / STEP_SHARE``, the larger: ``J`` is the sum of the
    wheels' longitudinal (``eta_x``) or cornering (``eta_y``) stiffness ``B C D mu_i F_z,i`` at
    the static loads and the told friction, over the speed ``|vx_hat|`` (not below the
    model's low-speed floor), and 1 for the yaw rate.
    """
    stiffness_x = 0.0
    stiffness_y = 0.0
    for wheel in range(WHEEL_COUNT):
        load = vehicle[LOAD_STATIC + wheel] * measurement[M_MU + wheel]
        stiffness_x += tyre[LONG_B + wheel] * tyre[LONG_C + wheel] * tyre[LONG_D + wheel] * load
        stiffness_y += tyre[LAT_B + wheel] * tyre[LAT_C + wheel] * tyre[LAT_D + wheel] * load
    per_speed = dt / (STEP_SHARE * max(abs(vx_hat), vehicle[LOW_SPEED_FLOOR]))
    eta_x = max(gains[G_ETA_FORCE], gains[G_K_VX] * stiffness_x * per_speed)
    eta_y = max(gains[G_ETA_FORCE], gains[G_K_VY] * stiffness_y * per_speed)
    eta_yaw = max(gains[G_ETA_YAW], gains[G_K_R] * dt / STEP_SHARE)
    return eta_x, eta_y, eta_yaw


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
def smo_rates(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit):
    """Right-hand side of eqs 42-44 for a step of ``dt``: ``(d vx_hat/dt, d vy_hat/dt, d r_hat/dt)``.

    Parameters
    ----------
    vehicle, tyre : the observer's kernel arrays (:func:`vestim.physics.model.kernel_parameters`)
    gains : float64[GAINS_SIZE]
    vx_hat, vy_hat, yaw_rate_hat : float
        The estimate [m/s, m/s, rad/s].
    measurement : float64[MEASUREMENT_SIZE]
    dt : float
        The step the rates are taken over [s] (it sets the boundary layers: :func:`rate_boundary_layers`).
    unit : float64[UNIT_SIZE]
        Scratch space (:func:`vestim.physics.model.unit_scratch`).
    """
    force_x_hat, force_y_hat, moment_z_hat = estimated_forces_at(vehicle, tyre, vx_hat, vy_hat, yaw_rate_hat, measurement, unit)
    layers = rate_boundary_layers(vehicle, tyre, gains, vx_hat, measurement, dt)
    return rates_of_forces(vehicle, gains, layers, vx_hat, vy_hat, yaw_rate_hat, measurement, force_x_hat, force_y_hat, moment_z_hat)


@njit(cache=True, error_model="numpy", inline="always")
def rates_of_forces(vehicle, gains, layers, vx_hat, vy_hat, yaw_rate_hat, measurement, force_x_hat, force_y_hat, moment_z_hat):
    """Eqs 42-44 given the model's ``(F_x_hat, F_y_hat, M_z_hat)`` [N, N, N m] at the estimate and the boundary layers ``layers`` (:func:`rate_boundary_layers`)."""
    ax = measurement[M_AX]
    ay = measurement[M_AY]
    yaw_rate = measurement[M_YAW_RATE]
    force_x = vehicle[MASS] * ax  # eq 36
    force_y = vehicle[MASS] * ay  # eq 37
    eta_x, eta_y, eta_yaw = layers
    rate_vx = vy_hat * yaw_rate + ax - gains[G_K_VX] * approximate_sign(force_x - force_x_hat, eta_x)  # 42
    rate_vy = -vx_hat * yaw_rate + ay - gains[G_K_VY] * approximate_sign(force_y - force_y_hat, eta_y)  # 43
    rate_r = moment_z_hat / vehicle[YAW_INERTIA] + gains[G_K_R] * approximate_sign(yaw_rate - yaw_rate_hat, eta_yaw)  # 44
    return rate_vx, rate_vy, rate_r


@njit(cache=True, error_model="numpy", inline="always")
def smo_step(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit):
    """One explicit Euler step of ``dt`` [s]: the estimate in, the estimate ``(vx_hat, vy_hat, r_hat)`` out.

    State in, state out (three numbers, not an array): a compiled loop over samples keeps
    the estimate in registers instead of storing and loading it at every sample.
    """
    rate_vx, rate_vy, rate_r = smo_rates(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit)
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


@njit(cache=True, error_model="numpy", inline="always")
def guarded_adaptive_smo_step(vehicle, tyre, gains, settings, friction, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit):
    """:func:`guarded_smo_step` with the friction adapted (:mod:`vestim.estimators.friction`): returns ``(vx_hat, vy_hat, r_hat, flags)``.

    The observer steps with the friction ``theta mu_i``: the model is evaluated once at the
    told friction ``mu_i`` and its forces scaled by ``theta`` (every tyre force is linear in the
    friction); ``theta`` is then adapted from the same evaluation, and the friction status left
    in ``friction``.  A sample that is not used leaves ``theta`` frozen; a reset estimate
    restarts the friction too.
    """
    told_x, told_y, told_moment = estimated_forces_at(vehicle, tyre, vx_hat, vy_hat, yaw_rate_hat, measurement, unit)
    scale = friction[F_SCALE]
    force_x_hat, force_y_hat, moment_z_hat = scale * told_x, scale * told_y, scale * told_moment
    layers = rate_boundary_layers(vehicle, tyre, gains, vx_hat, measurement, dt)
    rate_vx, rate_vy, rate_r = rates_of_forces(vehicle, gains, layers, vx_hat, vy_hat, yaw_rate_hat, measurement, force_x_hat, force_y_hat, moment_z_hat)
    if not plausible(measurement):
        friction[F_STATUS] = FRICTION_FROZEN
        return vx_hat, vy_hat, yaw_rate_hat, FLAG_SKIPPED
    adapt_friction(settings, friction, vehicle, measurement, yaw_rate_hat, force_x_hat, force_y_hat, told_moment, dt)
    vx_next, vy_next, yaw_rate_next, flags = guard_state(
        vx_hat + dt * rate_vx, vy_hat + dt * rate_vy, yaw_rate_hat + dt * rate_r, measurement, vehicle[WHEEL_RADIUS]
    )
    if flags & FLAG_RESET:
        restart_friction(settings, friction)
    return vx_next, vy_next, yaw_rate_next, flags


@njit(cache=True, error_model="numpy")
def adaptive_smo_update(vehicle, tyre, gains, settings, friction, estimate, measurement, dt, unit):
    """:func:`guarded_adaptive_smo_step` on the estimate array, in place; returns the flags (the streaming step's kernel)."""
    estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE], flags = guarded_adaptive_smo_step(
        vehicle, tyre, gains, settings, friction, estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE], measurement, dt, unit
    )
    return flags
