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

With ``--friction estimate`` the friction the observer uses is ``theta mu_i``, ``theta``
adapted at every step from the same model evaluation (:func:`guarded_adaptive_smo_step`,
:mod:`vestim.estimators.friction`).  The batch loop, the runner over a log in chunks, the
streaming class and the registration are in :mod:`vestim.estimators.smo`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.friction import F_SCALE, F_STATUS, FRICTION_FROZEN, adapt_friction, restart_friction
from vestim.estimators.guard import FLAG_RESET, FLAG_SKIPPED, guard_state, plausible
from vestim.layout import E_VX, E_VY, E_YAW_RATE, M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE
from vestim.physics.model import MASS, WHEEL_RADIUS, YAW_INERTIA, resultant_forces, unit_forces
from vestim.physics.params import ObserverGains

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
    force_x_hat, force_y_hat, moment_z_hat = estimated_forces_at(vehicle, tyre, vx_hat, vy_hat, yaw_rate_hat, measurement, unit)
    return rates_of_forces(vehicle, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, force_x_hat, force_y_hat, moment_z_hat)


@njit(cache=True, error_model="numpy", inline="always")
def rates_of_forces(vehicle, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, force_x_hat, force_y_hat, moment_z_hat):
    """Eqs 42-44 given the model's ``(F_x_hat, F_y_hat, M_z_hat)`` [N, N, N m] at the estimate."""
    ax = measurement[M_AX]
    ay = measurement[M_AY]
    yaw_rate = measurement[M_YAW_RATE]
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
    rate_vx, rate_vy, rate_r = rates_of_forces(vehicle, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, force_x_hat, force_y_hat, moment_z_hat)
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
