"""Sensor logs with truth from CommonRoad's multi-body model (a model nobody here wrote).

CommonRoad's axes are x forward, y to the right (yaw rate and steer positive to the right):
lateral velocity, lateral acceleration, yaw rate and steer change sign for ISO 8855; the
left wheels stay the left wheels.  Inputs are its own: steering-angle velocity (limited to
0.4 rad/s by the model) and a longitudinal acceleration demand that it turns into brake
(66% front) and drive (rear-wheel drive) torques.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: Output rate of the generated logs [Hz].
LOG_RATE = 1000.0
#: Integration step of the multi-body model [s] (RK4; a tenth of it changes vy by < 1 mm/s).
INTEGRATION_STEP = 1e-3


#: CommonRoad's three passenger cars: the parameter function of each (vehiclemodels.parameters_vehicle<N>).
CARS = {1: "Ford Escort", 2: "BMW 320i", 3: "VW Vanagon"}


def car_parameters(car: int = 2, peak_friction: float = 1.0):
    """CommonRoad's parameters of ``car`` (1, 2 or 3), the tyres' peak scaled by ``peak_friction`` (a wet road).

    The peak is PAC2002's ``p_dx1``, ``p_dy1`` (the friction coefficient at the nominal load); the
    cornering and longitudinal stiffness (``p_kx1``, ``p_ky1``) stay: on a real wet road the
    tyre's linear range barely changes, its limit does.
    """
    import importlib

    if car not in CARS:
        raise ValueError(f"CommonRoad car {car!r}: known 1, 2, 3")
    p = getattr(importlib.import_module(f"vehiclemodels.parameters_vehicle{car}"), f"parameters_vehicle{car}")()
    if peak_friction != 1.0:
        p.tire.p_dx1 *= peak_friction
        p.tire.p_dy1 *= peak_friction
    return p


#: PAC2002 combined-slip coefficients vestim reads ([tyre.combined]), as CommonRoad names them.
COMBINED_SLIP_KEYS = ("r_bx1", "r_bx2", "r_cx1", "r_ex1", "r_by1", "r_by2", "r_cy1", "r_ey1", "r_vy1", "r_vy4", "r_vy5", "r_vy6")


def vehicle_table(parameters) -> dict:
    """A CommonRoad car as a vestim vehicle file's tables (the conversion examples/vehicles/commonroad_vehicle2.toml documents).

    The yaw inertia is the whole car's about its CG: the sprung mass's ``I_z`` moved to the whole
    car's CG and the unsprung masses at the wheels; ``a``, ``b`` are kept.  The tyre curves are
    PAC2002's pure-slip coefficients at zero camber (``B = K / (C D)``), its combined slip as it is.
    """
    p, tyre = parameters, parameters.tire
    sprung = p.m - p.m_uf - p.m_ur
    cg_shift = (p.m_uf * p.a - p.m_ur * p.b) / p.m  # the whole car's CG ahead of the sprung mass's [m]
    yaw_inertia = (
        p.I_z + sprung * cg_shift**2 + p.m_uf * ((p.a - cg_shift) ** 2 + p.T_f**2 / 4) + p.m_ur * ((p.b + cg_shift) ** 2 + p.T_r**2 / 4)
    )
    return {
        "vehicle": {
            "mass": p.m, "yaw_inertia": yaw_inertia, "lf": p.a, "lr": p.b, "track_front": p.T_f, "track_rear": p.T_r,
            "cg_height": p.h_cg, "wheel_radius": p.R_w, "wheel_inertia": p.I_y_w,
        },
        "tyre": {
            "B": tyre.p_kx1 / (tyre.p_cx1 * tyre.p_dx1), "C": tyre.p_cx1, "D": tyre.p_dx1, "E": tyre.p_ex1,
            "lateral": {"B": abs(tyre.p_ky1) / (tyre.p_cy1 * tyre.p_dy1), "C": tyre.p_cy1, "D": tyre.p_dy1, "E": tyre.p_ey1},
            "combined": {key: getattr(tyre, key) for key in COMBINED_SLIP_KEYS},
        },
    }  # fmt: skip


def _simulate(steer_rate, acceleration, duration, speed, parameters=None, grip=1.0):
    """The drive of CommonRoad's multi-body model, driven to ``grip`` of a dry road's limit.

    ``grip`` < 1 drives the same path (steering) slower, at ``sqrt(grip)`` of the speed, and
    brakes and drives at ``grip`` of the demand: the lateral and longitudinal accelerations
    are ``grip`` of the dry road's, as a driver on a wet road would keep them.
    """
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    p = car_parameters() if parameters is None else parameters
    if grip != 1.0:
        speed, demand = speed * grip**0.5, acceleration
        acceleration = lambda t: grip * demand(t)  # noqa: E731
    x0 = init_mb([0.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0], p)

    def rhs(t, x):
        return np.array(vehicle_dynamics_mb(list(x), [steer_rate(t), acceleration(t)], p))

    # classical RK4 at a fixed step (adaptive solvers trip over the model's clamps)
    steps_per_sample = int(round(1.0 / (LOG_RATE * INTEGRATION_STEP)))
    count = int(round(duration * LOG_RATE)) + 1
    times = np.arange(count) / LOG_RATE
    states = np.empty((count, len(x0)))
    derivatives = np.empty_like(states)
    x = np.array(x0, dtype=float)
    h = INTEGRATION_STEP
    for k in range(count):
        t = times[k]
        states[k] = x
        derivatives[k] = rhs(t, x)
        for step in range(steps_per_sample):
            ts = t + step * h
            k1 = derivatives[k] if step == 0 else rhs(ts, x)
            k2 = rhs(ts + h / 2, x + h / 2 * k1)
            k3 = rhs(ts + h / 2, x + h / 2 * k2)
            k4 = rhs(ts + h, x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # CommonRoad (y right) body-frame quantities
    vx, vy, r, steer = states[:, 3], states[:, 10], states[:, 5], states[:, 2]
    ax = derivatives[:, 3] - r * vy  # sumX / m
    ay = derivatives[:, 10] + r * vx  # sumY_s / m_s
    return pd.DataFrame(
        {
            "t": times,
            "ax": ax,
            "ay": -ay,
            "yaw_rate": -r,
            "omega_fl": states[:, 23],
            "omega_fr": states[:, 24],
            "omega_rl": states[:, 25],
            "omega_rr": states[:, 26],
            "steer": -steer,
            "vx": vx,
            "vy": -vy,
        }
    )


def smooth_pulse(t, start, end, ramp=0.3):
    """1 from ``start`` to ``end`` [s], 0 outside, with raised-cosine ramps of ``ramp`` s (a driver's pedal or wheel, not a step)."""
    rise = np.clip((t - start) / ramp, 0.0, 1.0)
    fall = np.clip((end - t) / ramp, 0.0, 1.0)
    return np.minimum(0.5 - 0.5 * np.cos(np.pi * rise), 0.5 - 0.5 * np.cos(np.pi * fall))


def _lane_change_rate(t, start, period, amplitude):
    """Rate of a one-period sine of road-wheel angle (a lane change), CommonRoad's steering input."""
    if start <= t < start + period:
        return amplitude * 2.0 * np.pi / period * np.cos(2.0 * np.pi * (t - start) / period)
    return 0.0


def double_lane_change(parameters=None, grip=1.0):
    """25 m/s, a lane change out and one back (1.2 deg peak road-wheel angle, |ay| up to 4 m/s^2)."""

    def steer_rate(t):
        return _lane_change_rate(t, 1.0, 2.5, 0.021) - _lane_change_rate(t, 4.5, 2.5, 0.021)

    return _simulate(steer_rate, lambda t: 0.0, 8.0, 25.0, parameters, grip)


def braking_in_a_turn(parameters=None, grip=1.0):
    """20 m/s into a constant-radius turn (ay about 4 m/s^2), then braking at 3 m/s^2 in it."""

    def steer_rate(t):
        return 0.06 if 0.5 <= t < 1.0 else 0.0

    return _simulate(steer_rate, lambda t: -3.0 * float(smooth_pulse(np.array(t), 3.0, 6.0)), 7.0, 20.0, parameters, grip)


def weave_accelerating(parameters=None, grip=1.0):
    """A weave (steer sine, 0.5 Hz) while accelerating at 1.5 m/s^2 from 15 m/s."""

    def steer_rate(t):
        return 0.16 * np.cos(np.pi * (t - 1.0)) if 1.0 <= t < 7.0 else 0.0

    return _simulate(steer_rate, lambda t: 1.5 if t >= 0.5 else 0.0, 8.0, 15.0, parameters, grip)


def gentle_lane_change(parameters=None, grip=1.0):
    """15 m/s, one slow lane change (0.9 deg peak road-wheel angle over 4 s, |ay| about 1 m/s^2): town driving."""

    def steer_rate(t):
        return _lane_change_rate(t, 1.0, 4.0, 0.016)

    return _simulate(steer_rate, lambda t: 0.0, 7.0, 15.0, parameters, grip)


def steer_ramp(parameters=None, grip=1.0):
    """20 m/s, the steer ramped at 0.43 deg/s for 7 s (to 3 deg road-wheel angle, ay to 7.4-7.7 m/s^2 on a dry road): the linear range to near the limit."""

    def steer_rate(t):
        return 0.0075 if 1.0 <= t < 8.0 else 0.0

    return _simulate(steer_rate, lambda t: 0.0, 9.0, 20.0, parameters, grip)


def driving_in_a_turn(parameters=None, grip=1.0):
    """15 m/s into a constant-radius turn (ay about 3 m/s^2), then accelerating at 2 m/s^2 in it (rear-wheel drive)."""

    def steer_rate(t):
        return 0.08 if 0.5 <= t < 1.0 else 0.0

    return _simulate(steer_rate, lambda t: 2.0 * float(smooth_pulse(np.array(t), 3.0, 7.0)), 7.5, 15.0, parameters, grip)


def fast_weave(parameters=None, grip=1.0):
    """22 m/s, a weave of 2.3 deg road-wheel angle at 0.6 Hz (|ay| up to 7-8 m/s^2 on a dry road): near the limit."""

    def steer_rate(t):
        return 0.04 * 2.0 * np.pi * 0.6 * np.cos(2.0 * np.pi * 0.6 * (t - 1.0)) if 1.0 <= t < 1.0 + 4 / 0.6 else 0.0

    return _simulate(steer_rate, lambda t: 0.0, 9.0, 22.0, parameters, grip)


def calibration_drive(parameters=None, grip=1.0):
    """30 s of what a calibration drive does: steady, accelerating, braking, two lane changes and a weave, |a| within 4 m/s^2, from 15 m/s."""

    def steer_rate(t):
        return _lane_change_rate(t, 4.0, 3.0, 0.02) + _lane_change_rate(t, 17.0, 3.0, -0.02) + (0.05 * np.cos(np.pi * (t - 21.0)) if 21.0 <= t < 27.0 else 0.0)

    def acceleration(t):
        t = np.array(t)
        return float(2.0 * smooth_pulse(t, 8.0, 11.0) - 3.0 * smooth_pulse(t, 12.5, 15.0) + 1.5 * smooth_pulse(t, 23.0, 26.0) - 2.0 * smooth_pulse(t, 27.0, 29.0))

    return _simulate(steer_rate, acceleration, 30.0, 15.0, parameters, grip)


#: The drives the tests cross-validate on (CommonRoad's vehicle 2 on a dry road).
DRIVES = {"double-lane-change": double_lane_change, "braking-in-a-turn": braking_in_a_turn, "weave-accelerating": weave_accelerating}
#: Every drive of the generalization benchmark (benchmarks/generalization.py), gentle to near the limit.
ALL_DRIVES = {
    "gentle-lane-change": gentle_lane_change, **DRIVES, "driving-in-a-turn": driving_in_a_turn, "steer-ramp": steer_ramp, "fast-weave": fast_weave,
}  # fmt: skip
