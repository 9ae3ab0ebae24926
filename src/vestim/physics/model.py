"""The one copy of the vehicle physics (paper eqs 1-35, corrected), compiled.

Small pure functions over floats and flat arrays, compiled with ``numba.njit(cache=True)``.
The truth plant (:mod:`vestim.physics.plant`) and every estimator call these same functions,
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

Compiled form: the four wheels are the lanes of one loop in :func:`unit_forces`, which LLVM
runs in SIMD registers; per-wheel quantities are blocks of four entries of flat arrays, and
the kernels are inlined into their callers.  Why, and what it costs otherwise:
``docs/performance.md``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from vestim.constants import GRAVITY
from vestim.layout import S_OMEGA, S_VX, S_VY, S_YAW_RATE, WHEEL_COUNT, layout_blocks
from vestim.physics import fastmath
from vestim.physics.combined_slip import COMBINED_END, COMBINED_SLIP, combined_slip_entries, combined_slip_forces
from vestim.physics.params import Vehicle
from vestim.physics.tyre import TYRE_FIRST, TYRE_SIZE

#: Wheels ``0 .. STEERED_WHEELS - 1`` (fl, fr) steer; the rear wheels do not.
STEERED_WHEELS = 2
#: Speed floor of the slip denominators [m/s] (documented low-speed treatment).
LOW_SPEED = 0.5
#: Wheel spin rate below which a brake's torque fades linearly to zero [rad/s]
#: (a regularised dry friction: the brake holds a stopped wheel, never turns it backwards).
BRAKE_HOLD_SPEED = 0.5
#: Largest |steer| [rad] the kernels take: the domain of :func:`vestim.physics.fastmath.sin`
#: (:data:`vestim.physics.fastmath.SIN_DOMAIN`); the estimators' plausibility bound is 1.2 rad.
STEER_DOMAIN = fastmath.SIN_DOMAIN

# --- layout of the flat vehicle array (kernel form of vestim.physics.params.Vehicle) ---
#: Its blocks in order, ``(name, entries, unit)``: a block of 4 is per wheel, fl, fr, rl, rr.  The offsets below
#: are derived from it, and so are the exported C's parameter names (vestim.deploy.naming).
VEHICLE_LAYOUT = (
    ("mass", 1, "kg"), ("yaw_inertia", 1, "kg m^2"), ("wheel_radius", 1, "m"), ("wheel_inertia", 1, "kg m^2"),
    ("low_speed_floor", 1, "m/s"),  # the slip denominators' speed floor (LOW_SPEED)
    ("wheel_x", 4, "m"), ("wheel_y", 4, "m"),  # the wheel centres' x_i, y_i
    ("load_static", 4, "N"), ("load_per_ax", 4, "N per m/s^2"), ("load_per_ay", 4, "N per m/s^2"),  # F_z,i and dF_z,i/da_x, dF_z,i/da_y
    ("wheel_steer", 4, "-"),  # a wheel's steer angle per unit front road-wheel angle (1, 1, 0, 0)
)  # fmt: skip


_VEHICLE_FIRST = {name: first for name, first, _, _ in layout_blocks(VEHICLE_LAYOUT)}
MASS, YAW_INERTIA, WHEEL_RADIUS, WHEEL_INERTIA, LOW_SPEED_FLOOR = (_VEHICLE_FIRST[name] for name in ("mass", "yaw_inertia", "wheel_radius", "wheel_inertia", "low_speed_floor"))
WHEEL_X, WHEEL_Y, WHEEL_STEER = _VEHICLE_FIRST["wheel_x"], _VEHICLE_FIRST["wheel_y"], _VEHICLE_FIRST["wheel_steer"]
LOAD_STATIC, LOAD_PER_AX, LOAD_PER_AY = _VEHICLE_FIRST["load_static"], _VEHICLE_FIRST["load_per_ax"], _VEHICLE_FIRST["load_per_ay"]
VEHICLE_SIZE = sum(entries for _, entries, _ in VEHICLE_LAYOUT)

# --- the flat tyre array: its layout is vestim.physics.tyre.TYRE_LAYOUT (the pure-slip curves, then combined slip) ---
LONG_B, LAT_B = TYRE_FIRST["long_B"], TYRE_FIRST["lat_B"]  # stiffness factor B of the longitudinal and lateral curves
LONG_C, LAT_C = TYRE_FIRST["long_C"], TYRE_FIRST["lat_C"]  # shape factor C
LONG_D, LAT_D = TYRE_FIRST["long_D"], TYRE_FIRST["lat_D"]  # peak D divided by the nominal mu
LONG_E, LAT_E = TYRE_FIRST["long_E"], TYRE_FIRST["lat_E"]  # curvature factor E

# --- layout of the flat scratch filled by unit_forces (allocate with unit_scratch) ---
UNIT_TYRE_LONG = 0  # 4 entries: tyre-frame longitudinal force per unit load [-]
UNIT_BODY_X = 4  # 4 entries: body-frame x force per unit load [-]
UNIT_BODY_Y = 8  # 4 entries: body-frame y force per unit load [-]
UNIT_WHEEL_VX = 12  # 4 entries: wheel-frame longitudinal velocity V_x,i of the wheel centre [m/s] (eq 25)
UNIT_SIZE = 16


class KernelParameters(NamedTuple):
    """A vehicle in the kernels' flat form (see the layout constants of this module)."""

    vehicle: np.ndarray  # float64[VEHICLE_SIZE]
    tyre: np.ndarray  # float64[TYRE_SIZE]


def kernel_parameters(vehicle: Vehicle) -> KernelParameters:
    """Convert a validated :class:`~vestim.physics.params.Vehicle` once to the kernels' arrays."""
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
    flat[WHEEL_STEER : WHEEL_STEER + 4] = [1.0 if wheel < STEERED_WHEELS else 0.0 for wheel in range(WHEEL_COUNT)]

    tyre = np.zeros(TYRE_SIZE)
    blocks = ((LONG_B, LONG_C, LONG_D, LONG_E), (LAT_B, LAT_C, LAT_D, LAT_E))
    for wheel, axle in enumerate((vehicle.tyre_front, vehicle.tyre_front, vehicle.tyre_rear, vehicle.tyre_rear)):
        for offsets, curve in zip(blocks, (axle.longitudinal, axle.lateral)):
            for offset, value in zip(offsets, (curve.B, curve.C, curve.D / vehicle.nominal_mu, curve.E)):
                tyre[offset + wheel] = value
    tyre[COMBINED_SLIP:COMBINED_END] = combined_slip_entries(vehicle.combined_slip)
    return KernelParameters(vehicle=flat, tyre=tyre)


@njit(cache=True)
def unit_scratch():
    """A new scratch array for :func:`unit_forces`: float64[UNIT_SIZE] (uninitialised)."""
    return np.empty(UNIT_SIZE)


@njit(cache=True, error_model="numpy", forceinline=True)
def wheel_centre_velocity(vehicle, wheel, vx, vy, yaw_rate):
    """Velocity of a wheel centre in body axes (eqs 27-34, erratum 2).

    Returns ``(v_x,i, v_y,i)`` [m/s] with ``v_x,i = vx - r y_i`` and ``v_y,i = vy + r x_i``.
    """
    return (vx - yaw_rate * vehicle[WHEEL_Y + wheel], vy + yaw_rate * vehicle[WHEEL_X + wheel])


@njit(cache=True, error_model="numpy", forceinline=True)
def wheel_frame_velocity(vehicle, wheel, vx, vy, yaw_rate, cos_steer, sin_steer):
    """Velocity of a wheel centre in the wheel's axes: ``(V_x,i, V_y,i)`` [m/s] (eq 25).

    The body-frame velocity of :func:`wheel_centre_velocity` turned by the wheel's steer
    angle (given by its cosine and sine).
    """
    v_body_x, v_body_y = wheel_centre_velocity(vehicle, wheel, vx, vy, yaw_rate)
    return (v_body_x * cos_steer + v_body_y * sin_steer, -v_body_x * sin_steer + v_body_y * cos_steer)


@njit(cache=True, error_model="numpy", forceinline=True)
def slips_of_wheel_velocity(v_wheel_x, v_wheel_y, omega, wheel_radius, speed_floor):
    """Slip ratio and lateral slip ``sin(alpha)`` from the wheel-frame velocity (eqs 23, 24, 26).

    Parameters
    ----------
    v_wheel_x, v_wheel_y : float
        ``V_x,i, V_y,i`` [m/s] (:func:`wheel_frame_velocity`).
    omega : float
        Wheel spin rate [rad/s].
    wheel_radius, speed_floor : float
        ``vehicle[WHEEL_RADIUS]`` [m] and ``vehicle[LOW_SPEED_FLOOR]`` [m/s], passed as numbers
        (read once, before the wheel loop of :func:`unit_forces`).

    Returns
    -------
    (slip_ratio, lateral_slip) : (float, float)
        ``(omega R - V_x,i) / d`` and ``-V_y,i / sqrt(V_y,i^2 + d^2)`` with
        ``d = max(|V_x,i|, LOW_SPEED)``.
    """
    denominator = max(abs(v_wheel_x), speed_floor)
    slip_ratio = (omega * wheel_radius - v_wheel_x) / denominator  # eq 23
    # eqs 24, 26: -V_y,i / sqrt(q), q = V_y,i^2 + d^2 >= LOW_SPEED^2, as (-V_y,i / q) sqrt(q):
    # the division and the square root run side by side instead of one after the other
    speed_square = v_wheel_y * v_wheel_y + denominator * denominator
    lateral_slip = (-v_wheel_y / speed_square) * math.sqrt(speed_square)
    return slip_ratio, lateral_slip


@njit(cache=True, error_model="numpy", forceinline=True)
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
        Cosine and sine of the wheel's steer angle (computed once per call by the caller).

    Returns
    -------
    (slip_ratio, lateral_slip) : (float, float)
        ``(omega R - V_x,i) / max(|V_x,i|, LOW_SPEED)`` and ``sin(alpha_i)``.
    """
    v_wheel_x, v_wheel_y = wheel_frame_velocity(vehicle, wheel, vx, vy, yaw_rate, cos_steer, sin_steer)
    return slips_of_wheel_velocity(v_wheel_x, v_wheel_y, omega, vehicle[WHEEL_RADIUS], vehicle[LOW_SPEED_FLOOR])


@njit(cache=True, error_model="numpy", forceinline=True)
def tyre_forces_per_load(tyre, wheel, slip_ratio, lateral_slip, mu):
    """Tyre-frame forces per unit normal load (eqs 13-15) on a road of friction ``mu``.

    Returns ``(F_t,i / F_z,i, F_s,i / F_z,i)``, each curve scaled by ``mu / nominal_mu``
    (the Magic Formula of :func:`vestim.physics.fastmath.magic_formula`).
    """
    traction = mu * fastmath.magic_formula(
        slip_ratio, tyre[LONG_B + wheel], tyre[LONG_C + wheel], tyre[LONG_D + wheel], tyre[LONG_E + wheel]
    )
    side = mu * fastmath.magic_formula(
        lateral_slip, tyre[LAT_B + wheel], tyre[LAT_C + wheel], tyre[LAT_D + wheel], tyre[LAT_E + wheel]
    )
    return traction, side


@njit(cache=True, error_model="numpy", forceinline=True)
def body_forces(traction, side, cos_steer, sin_steer):
    """Tyre-frame forces to body axes (eqs 4-11): ``(F_x,i, F_y,i)``."""
    return (traction * cos_steer - side * sin_steer, traction * sin_steer + side * cos_steer)


@njit(cache=True, error_model="numpy", forceinline=True)
def normal_load(vehicle, wheel, ax, ay):
    """Normal load of one wheel [N] from the CG accelerations (eqs 19-22, erratum 5); >= 0."""
    load = vehicle[LOAD_STATIC + wheel] + vehicle[LOAD_PER_AX + wheel] * ax + vehicle[LOAD_PER_AY + wheel] * ay
    return max(load, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, unit):
    """Forces per unit load of the four wheels (eqs 4-15, 23-34), into ``unit``.

    Parameters
    ----------
    vehicle, tyre : a vehicle's kernel arrays (:func:`kernel_parameters`)
    vx, vy, yaw_rate : float
        Chassis state [m/s, m/s, rad/s].
    omega, mu : float64[WHEEL_COUNT]
        Wheel spin rates [rad/s] and road friction [-] of fl, fr, rl, rr.
    steer : float
        Front road-wheel angle [rad], ``|steer| <= STEER_DOMAIN``; each wheel turns by
        ``vehicle[WHEEL_STEER + i] * steer`` (the front wheels by ``steer``, the rear ones
        not at all).
    unit : float64[UNIT_SIZE]
        Receives the blocks ``UNIT_*`` (:func:`unit_scratch`).

    Notes
    -----
    One loop over the wheels, run in SIMD registers: every function it calls is inlined, the
    steer of each wheel comes from ``WHEEL_STEER`` (no test on the wheel index), and the trip
    count is the length of a slice of the vehicle array (see ``docs/performance.md``); with combined slip, its own copy.
    """
    if tyre[COMBINED_SLIP] == 0.0:  # decided once, outside the wheel loop: each loop has no branch
        _wheel_unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, unit, False)
    else:  # combined slip (vestim.physics.combined_slip)
        combined_unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, unit)


@njit(cache=True, error_model="numpy")
def combined_unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, unit):  # called, not inlined: inlined, it doubled every caller's compile time
    _wheel_unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, unit, True)


@njit(cache=True, error_model="numpy", inline="always")
def _wheel_unit_forces(vehicle, tyre, vx, vy, yaw_rate, omega, steer, mu, unit, combined):
    """The wheel loop of :func:`unit_forces`, with combined slip or without (``combined``, a constant where inlined)."""
    wheel_radius = vehicle[WHEEL_RADIUS]
    speed_floor = vehicle[LOW_SPEED_FLOOR]
    for wheel in range(vehicle[WHEEL_X : WHEEL_X + WHEEL_COUNT].shape[0]):
        wheel_steer = vehicle[WHEEL_STEER + wheel] * steer
        cos_steer = fastmath.cos(wheel_steer)
        sin_steer = fastmath.sin(wheel_steer)
        v_wheel_x, v_wheel_y = wheel_frame_velocity(vehicle, wheel, vx, vy, yaw_rate, cos_steer, sin_steer)
        slip_ratio, lateral_slip = slips_of_wheel_velocity(v_wheel_x, v_wheel_y, omega[wheel], wheel_radius, speed_floor)
        traction, side = tyre_forces_per_load(tyre, wheel, slip_ratio, lateral_slip, mu[wheel])
        if combined:
            traction, side = combined_slip_forces(tyre, slip_ratio, lateral_slip, mu[wheel] * tyre[LAT_D + wheel], traction, side)
        force_x, force_y = body_forces(traction, side, cos_steer, sin_steer)
        unit[UNIT_TYRE_LONG + wheel] = traction
        unit[UNIT_BODY_X + wheel] = force_x
        unit[UNIT_BODY_Y + wheel] = force_y
        unit[UNIT_WHEEL_VX + wheel] = v_wheel_x


@njit(cache=True, error_model="numpy", inline="always")
def resultant_forces(vehicle, unit, ax, ay):
    """Body-frame resultants ``(F_x, F_y, M_z)`` with loads from ``(ax, ay)`` (eqs 36-38).

    ``M_z = sum_i x_i F_y,i - y_i F_x,i`` (erratum 3).
    """
    force_x = 0.0
    force_y = 0.0
    moment_z = 0.0
    for wheel in range(WHEEL_COUNT):
        load = normal_load(vehicle, wheel, ax, ay)
        wheel_fx = load * unit[UNIT_BODY_X + wheel]
        wheel_fy = load * unit[UNIT_BODY_Y + wheel]
        force_x += wheel_fx
        force_y += wheel_fy
        moment_z += vehicle[WHEEL_X + wheel] * wheel_fy - vehicle[WHEEL_Y + wheel] * wheel_fx
    return force_x, force_y, moment_z


@njit(cache=True, error_model="numpy", inline="always")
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
    for wheel in range(WHEEL_COUNT):
        unit_x = unit[UNIT_BODY_X + wheel]
        unit_y = unit[UNIT_BODY_Y + wheel]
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


@njit(cache=True, error_model="numpy", forceinline=True)
def brake_torque(brake, omega):
    """Torque [N m] of a brake applying ``brake`` >= 0 [N m] to a wheel spinning at ``omega`` [rad/s].

    Opposes the rotation: ``-brake sign(omega)`` above :data:`BRAKE_HOLD_SPEED`, linear in
    ``omega`` below it, so a brake stops a wheel and holds it rather than reversing it.
    """
    return -brake * omega / max(abs(omega), BRAKE_HOLD_SPEED)


@njit(cache=True, error_model="numpy", inline="always")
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
    unit : float64[UNIT_SIZE]
        Scratch space (:func:`unit_scratch`).
    out : float64[STATE_SIZE]
        Receives the derivative.

    Returns
    -------
    (ax, ay) : (float, float)
        The CG accelerations [m/s^2], what ideal accelerometers read.
    """
    # the inertias as reciprocals, computed while the forces are: a multiplication at the end
    # of the chain of dependent operations (each RK4 stage waits for it) instead of a division
    inverse_mass = 1.0 / vehicle[MASS]
    inverse_yaw_inertia = 1.0 / vehicle[YAW_INERTIA]
    inverse_wheel_inertia = 1.0 / vehicle[WHEEL_INERTIA]
    vx = state[S_VX]
    vy = state[S_VY]
    yaw_rate = state[S_YAW_RATE]
    unit_forces(vehicle, tyre, vx, vy, yaw_rate, state[S_OMEGA : S_OMEGA + 4], steer, mu, unit)
    ax_loads, ay_loads = consistent_accelerations(vehicle, unit)
    force_x, force_y, moment_z = resultant_forces(vehicle, unit, ax_loads, ay_loads)
    ax = force_x * inverse_mass
    ay = force_y * inverse_mass
    out[S_VX] = ax + vy * yaw_rate  # eq 1
    out[S_VY] = ay - vx * yaw_rate  # eq 2
    out[S_YAW_RATE] = moment_z * inverse_yaw_inertia  # eq 3, erratum 3
    for wheel in range(WHEEL_COUNT):
        traction = normal_load(vehicle, wheel, ax_loads, ay_loads) * unit[UNIT_TYRE_LONG + wheel]
        wheel_torque = torque[wheel] + brake_torque(brake[wheel], state[S_OMEGA + wheel])
        # eq 35, erratum 4: I_w domega/dt = T - R_w F_t
        out[S_OMEGA + wheel] = (wheel_torque - vehicle[WHEEL_RADIUS] * traction) * inverse_wheel_inertia
    return ax, ay
