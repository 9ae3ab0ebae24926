"""The one copy of the vehicle physics (paper eqs 1-35, corrected), compiled.

Small pure functions over floats and flat arrays, compiled with ``numba.njit(cache=True)``.
The truth plant (:mod:`vestim.plant`) and every estimator call these same functions,
each with its own parameter arrays (an observer's may be perturbed).

Conventions: ISO 8855 (x forward, y left, z up, yaw rate > 0 turning left, steer > 0
left); SI units; wheels in the order fl, fr, rl, rr; wheel ``i`` sits at
``(x_i, y_i)`` = fl ``(lf, +bf/2)``, fr ``(lf, -bf/2)``, rl ``(-lr, +br/2)``,
rr ``(-lr, -br/2)``.

Low-speed treatment (erratum 6): the slip ratio divides by
``max(|V_x,i|, LOW_SPEED)`` instead of ``V_x,i`` (eq 23), and the slip angle uses the
same floor, ``alpha_i = -atan2(V_y,i, max(|V_x,i|, LOW_SPEED))`` with ``V_x,i, V_y,i``
the wheel-frame velocities.  Above ``LOW_SPEED`` forward this is exactly eqs (23)-(26);
at standstill nothing divides by zero; in reverse the forces keep opposing the
sliding velocity.

Load transfer (erratum 5): normal loads follow the CG accelerations
``ax = dvx/dt - vy r`` and ``ay = dvy/dt + vx r`` (eqs 19-22 with those in place of
``dvx/dt, dvy/dt``).  Loads are affine in (ax, ay) and, for given slips, the forces
are proportional to the loads, so the plant's algebraic loop is a 2x2 linear system,
solved exactly in :func:`plant_derivative`.  A load that would be negative (a wheel
lifting) is clamped to zero.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vestim.params import GRAVITY, Vehicle
from vestim.tyre import magic_formula

#: Wheel names in kernel order.
WHEELS = ("fl", "fr", "rl", "rr")
#: Speed floor of the slip denominators [m/s] (documented low-speed treatment).
LOW_SPEED = 0.5
#: Wheel spin rate below which a brake's torque fades linearly to zero [rad/s]
#: (a regularised dry friction: the brake holds a stopped wheel, never turns it backwards).
BRAKE_HOLD_SPEED = 0.5

# --- layout of the flat vehicle array (kernel form of vestim.params.Vehicle) ---
MASS = 0  # kg
YAW_INERTIA = 1  # kg m^2
WHEEL_RADIUS = 2  # m
WHEEL_INERTIA = 3  # kg m^2
LOW_SPEED_FLOOR = 4  # m/s
WHEEL_X = 5  # 4 entries: x_i of fl, fr, rl, rr [m]
WHEEL_Y = 9  # 4 entries: y_i [m]
LOAD_STATIC = 13  # 4 entries: static normal load [N]
LOAD_PER_AX = 17  # 4 entries: dFz_i/dax [N per m/s^2]
LOAD_PER_AY = 21  # 4 entries: dFz_i/day [N per m/s^2]
VEHICLE_SIZE = 25

# --- layout of the tyre array, one row per wheel ---
LONG_B, LONG_C, LONG_D, LONG_E = 0, 1, 2, 3  # longitudinal curve; D divided by nominal mu
LAT_B, LAT_C, LAT_D, LAT_E = 4, 5, 6, 7  # lateral curve; D divided by nominal mu
TYRE_SIZE = 8

# --- layout of the plant state ---
VX = 0  # m/s, longitudinal velocity of the CG
VY = 1  # m/s, lateral velocity of the CG
YAW_RATE = 2  # rad/s
OMEGA = 3  # 4 entries: wheel spin rates fl, fr, rl, rr [rad/s]
STATE_SIZE = 7

# --- layout of the per-wheel scratch rows filled by unit_forces ---
UNIT_TYRE_LONG = 0  # tyre-frame longitudinal force per unit load [-]
UNIT_BODY_X = 1  # body-frame x force per unit load [-]
UNIT_BODY_Y = 2  # body-frame y force per unit load [-]
UNIT_SIZE = 3


class KernelParameters(NamedTuple):
    """A vehicle in the kernels' flat form (see the layout constants of this module)."""

    vehicle: np.ndarray  # float64[VEHICLE_SIZE]
    tyre: np.ndarray  # float64[4, TYRE_SIZE]


def kernel_parameters(vehicle: Vehicle) -> KernelParameters:
    """Convert a validated :class:`~vestim.params.Vehicle` once to the kernels' arrays."""
    flat = np.zeros(VEHICLE_SIZE)
    flat[MASS] = vehicle.mass
    flat[YAW_INERTIA] = vehicle.yaw_inertia
    flat[WHEEL_RADIUS] = vehicle.wheel_radius
    flat[WHEEL_INERTIA] = vehicle.wheel_inertia
    flat[LOW_SPEED_FLOOR] = LOW_SPEED
    half_front, half_rear = vehicle.track_front / 2.0, vehicle.track_rear / 2.0
    flat[WHEEL_X : WHEEL_X + 4] = (vehicle.lf, vehicle.lf, -vehicle.lr, -vehicle.lr)
    flat[WHEEL_Y : WHEEL_Y + 4] = (half_front, -half_front, half_rear, -half_rear)
    # eqs 19-22, corrected: Fz_i = m/L (g l_other/2 -/+ ax h/2 -/+ (l_other/b) ay h)
    m, h, length = vehicle.mass, vehicle.cg_height, vehicle.wheelbase
    flat[LOAD_STATIC : LOAD_STATIC + 4] = (
        m * GRAVITY * vehicle.lr / (2 * length),
        m * GRAVITY * vehicle.lr / (2 * length),
        m * GRAVITY * vehicle.lf / (2 * length),
        m * GRAVITY * vehicle.lf / (2 * length),
    )
    flat[LOAD_PER_AX : LOAD_PER_AX + 4] = (-m * h / (2 * length),) * 2 + (m * h / (2 * length),) * 2
    front_roll = m * h * vehicle.lr / (length * vehicle.track_front)
    rear_roll = m * h * vehicle.lf / (length * vehicle.track_rear)
    # ay > 0 (to the left) loads the right wheels
    flat[LOAD_PER_AY : LOAD_PER_AY + 4] = (-front_roll, front_roll, -rear_roll, rear_roll)

    tyre = np.zeros((4, TYRE_SIZE))
    for wheel, axle in enumerate((vehicle.tyre_front, vehicle.tyre_front, vehicle.tyre_rear, vehicle.tyre_rear)):
        for offset, curve in ((LONG_B, axle.longitudinal), (LAT_B, axle.lateral)):
            tyre[wheel, offset : offset + 4] = (curve.B, curve.C, curve.D / vehicle.nominal_mu, curve.E)
    return KernelParameters(vehicle=flat, tyre=tyre)


@njit(cache=True)
def wheel_centre_velocity(vehicle, wheel, vx, vy, yaw_rate):
    """Velocity of a wheel centre in body axes (eqs 27-34, erratum 2).

    Returns ``(v_x,i, v_y,i)`` [m/s] with ``v_x,i = vx - r y_i`` and ``v_y,i = vy + r x_i``.
    """
    return (vx - yaw_rate * vehicle[WHEEL_Y + wheel], vy + yaw_rate * vehicle[WHEEL_X + wheel])


@njit(cache=True)
def wheel_slips(vehicle, wheel, vx, vy, yaw_rate, omega, cos_steer, sin_steer):
    """Longitudinal slip ratio and lateral slip ``sin(alpha)`` of one wheel (eqs 23-26).

    Parameters
    ----------
    vehicle : float64[VEHICLE_SIZE]
    wheel : int
        0..3 for fl, fr, rl, rr.
    vx, vy, yaw_rate : float
        Chassis state [m/s, m/s, rad/s].
    omega : float
        Wheel spin rate [rad/s].
    cos_steer, sin_steer : float
        Cosine and sine of the wheel's steer angle (computed once per step by the caller).

    Returns
    -------
    (slip_ratio, lateral_slip) : (float, float)
        ``(omega R - V_x,i) / max(|V_x,i|, LOW_SPEED)`` and ``sin(alpha_i)``.
    """
    v_body_x, v_body_y = wheel_centre_velocity(vehicle, wheel, vx, vy, yaw_rate)
    v_wheel_x = v_body_x * cos_steer + v_body_y * sin_steer  # eq 25: V_x,i
    v_wheel_y = -v_body_x * sin_steer + v_body_y * cos_steer
    denominator = max(abs(v_wheel_x), vehicle[LOW_SPEED_FLOOR])
    slip_ratio = (omega * vehicle[WHEEL_RADIUS] - v_wheel_x) / denominator  # eq 23
    lateral_slip = -v_wheel_y / math.sqrt(v_wheel_y * v_wheel_y + denominator * denominator)  # eqs 24, 26
    return slip_ratio, lateral_slip


@njit(cache=True)
def tyre_forces_per_load(tyre, wheel, slip_ratio, lateral_slip, mu):
    """Tyre-frame forces per unit normal load (eqs 13-15) on a road of friction ``mu``.

    Returns ``(F_t,i / F_z,i, F_s,i / F_z,i)``, each curve scaled by ``mu / nominal_mu``.
    """
    traction = mu * magic_formula(
        slip_ratio, tyre[wheel, LONG_B], tyre[wheel, LONG_C], tyre[wheel, LONG_D], tyre[wheel, LONG_E]
    )
    side = mu * magic_formula(
        lateral_slip, tyre[wheel, LAT_B], tyre[wheel, LAT_C], tyre[wheel, LAT_D], tyre[wheel, LAT_E]
    )
    return traction, side


@njit(cache=True)
def body_forces(traction, side, cos_steer, sin_steer):
    """Tyre-frame forces to body axes (eqs 4-11): ``(F_x,i, F_y,i)``."""
    return (traction * cos_steer - side * sin_steer, traction * sin_steer + side * cos_steer)


@njit(cache=True)
def normal_load(vehicle, wheel, ax, ay):
    """Normal load of one wheel [N] from the CG accelerations (eqs 19-22, erratum 5); >= 0."""
    load = vehicle[LOAD_STATIC + wheel] + vehicle[LOAD_PER_AX + wheel] * ax + vehicle[LOAD_PER_AY + wheel] * ay
    return max(load, 0.0)


@njit(cache=True)
def unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, out):
    """Forces per unit load of the four wheels, into ``out`` (float64[4, UNIT_SIZE]).

    ``omega`` and ``mu`` are arrays of four (fl, fr, rl, rr); only the front wheels steer.
    The front-wheel trigonometry is computed once here.
    """
    cos_front = math.cos(steer)
    sin_front = math.sin(steer)
    for wheel in range(4):
        if wheel < 2:
            cos_steer, sin_steer = cos_front, sin_front
        else:
            cos_steer, sin_steer = 1.0, 0.0
        slip_ratio, lateral_slip = wheel_slips(vehicle, wheel, vx, vy, yaw_rate, omega[wheel], cos_steer, sin_steer)
        traction, side = tyre_forces_per_load(tyre, wheel, slip_ratio, lateral_slip, mu[wheel])
        force_x, force_y = body_forces(traction, side, cos_steer, sin_steer)
        out[wheel, UNIT_TYRE_LONG] = traction
        out[wheel, UNIT_BODY_X] = force_x
        out[wheel, UNIT_BODY_Y] = force_y


@njit(cache=True)
def resultant_forces(vehicle, unit, ax, ay):
    """Body-frame resultants ``(F_x, F_y, M_z)`` with loads from ``(ax, ay)`` (eqs 36-38).

    ``M_z = sum_i x_i F_y,i - y_i F_x,i`` (erratum 3).
    """
    force_x = 0.0
    force_y = 0.0
    moment_z = 0.0
    for wheel in range(4):
        load = normal_load(vehicle, wheel, ax, ay)
        wheel_fx = load * unit[wheel, UNIT_BODY_X]
        wheel_fy = load * unit[wheel, UNIT_BODY_Y]
        force_x += wheel_fx
        force_y += wheel_fy
        moment_z += vehicle[WHEEL_X + wheel] * wheel_fy - vehicle[WHEEL_Y + wheel] * wheel_fx
    return force_x, force_y, moment_z


@njit(cache=True)
def consistent_accelerations(vehicle, unit):
    """CG accelerations ``(ax, ay)`` consistent with the loads they cause.

    For given slips each force is its load times a unit force, and loads are affine
    in (ax, ay): ``m a = sum_i (Fz0_i + Kx_i ax + Ky_i ay) g_i`` is a 2x2 linear system.
    """
    mass = vehicle[MASS]
    a11 = mass
    a12 = 0.0
    a21 = 0.0
    a22 = mass
    rhs_x = 0.0
    rhs_y = 0.0
    for wheel in range(4):
        unit_x = unit[wheel, UNIT_BODY_X]
        unit_y = unit[wheel, UNIT_BODY_Y]
        per_ax = vehicle[LOAD_PER_AX + wheel]
        per_ay = vehicle[LOAD_PER_AY + wheel]
        a11 -= per_ax * unit_x
        a12 -= per_ay * unit_x
        a21 -= per_ax * unit_y
        a22 -= per_ay * unit_y
        rhs_x += vehicle[LOAD_STATIC + wheel] * unit_x
        rhs_y += vehicle[LOAD_STATIC + wheel] * unit_y
    determinant = a11 * a22 - a12 * a21
    return ((rhs_x * a22 - a12 * rhs_y) / determinant, (a11 * rhs_y - a21 * rhs_x) / determinant)


@njit(cache=True)
def brake_torque(brake, omega):
    """Torque [N m] of a brake applying ``brake`` >= 0 [N m] to a wheel spinning at ``omega`` [rad/s].

    Opposes the rotation: ``-brake sign(omega)`` above :data:`BRAKE_HOLD_SPEED`, linear in
    ``omega`` below it, so a brake stops a wheel and holds it rather than reversing it.
    """
    return -brake * omega / max(abs(omega), BRAKE_HOLD_SPEED)


@njit(cache=True)
def plant_derivative(vehicle, tyre, state, steer, torque, brake, mu, unit, out):
    """Time derivative of the plant state (eqs 1-3, 35, corrected), into ``out``.

    Parameters
    ----------
    vehicle, tyre : the truth vehicle's kernel arrays
    state : float64[STATE_SIZE]
        ``vx, vy, yaw_rate, omega_fl, omega_fr, omega_rl, omega_rr``.
    steer : float
        Front road-wheel angle [rad].
    torque, brake, mu : float64[4]
        Per wheel: drive torque [N m] (> 0 forwards, < 0 backwards, whatever the wheel's
        rotation: a drivetrain); brake torque [N m] (>= 0, opposes the rotation,
        :func:`brake_torque`); road friction [-].
    unit : float64[4, UNIT_SIZE]
        Scratch space.
    out : float64[STATE_SIZE]
        Receives the derivative.

    Returns
    -------
    (ax, ay) : (float, float)
        The CG accelerations [m/s^2], what ideal accelerometers read.
    """
    vx = state[VX]
    vy = state[VY]
    yaw_rate = state[YAW_RATE]
    unit_forces(vehicle, tyre, vx, vy, yaw_rate, state[OMEGA : OMEGA + 4], steer, mu, unit)
    ax_loads, ay_loads = consistent_accelerations(vehicle, unit)
    force_x, force_y, moment_z = resultant_forces(vehicle, unit, ax_loads, ay_loads)
    ax = force_x / vehicle[MASS]
    ay = force_y / vehicle[MASS]
    out[VX] = ax + vy * yaw_rate  # eq 1
    out[VY] = ay - vx * yaw_rate  # eq 2
    out[YAW_RATE] = moment_z / vehicle[YAW_INERTIA]  # eq 3, erratum 3
    for wheel in range(4):
        traction = normal_load(vehicle, wheel, ax_loads, ay_loads) * unit[wheel, UNIT_TYRE_LONG]
        wheel_torque = torque[wheel] + brake_torque(brake[wheel], state[OMEGA + wheel])
        # eq 35, erratum 4: I_w domega/dt = T - R_w F_t
        out[OMEGA + wheel] = (wheel_torque - vehicle[WHEEL_RADIUS] * traction) / vehicle[WHEEL_INERTIA]
    return ax, ay
