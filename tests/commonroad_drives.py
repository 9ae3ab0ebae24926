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


def _simulate(steer_rate, acceleration, duration, speed):
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    p = parameters_vehicle2()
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


def _smooth_pulse(t, start, end, ramp=0.3):
    rise = np.clip((t - start) / ramp, 0.0, 1.0)
    fall = np.clip((end - t) / ramp, 0.0, 1.0)
    return np.minimum(0.5 - 0.5 * np.cos(np.pi * rise), 0.5 - 0.5 * np.cos(np.pi * fall))


def _lane_change_rate(t, start, period, amplitude):
    """Rate of a one-period sine of road-wheel angle (a lane change), CommonRoad's steering input."""
    if start <= t < start + period:
        return amplitude * 2.0 * np.pi / period * np.cos(2.0 * np.pi * (t - start) / period)
    return 0.0


def double_lane_change():
    """25 m/s, a lane change out and one back (1.2 deg peak road-wheel angle, |ay| up to 4 m/s^2)."""

    def steer_rate(t):
        return _lane_change_rate(t, 1.0, 2.5, 0.021) - _lane_change_rate(t, 4.5, 2.5, 0.021)

    return _simulate(steer_rate, lambda t: 0.0, 8.0, 25.0)


def braking_in_a_turn():
    """20 m/s into a constant-radius turn (ay about 4 m/s^2), then braking at 3 m/s^2 in it."""

    def steer_rate(t):
        return 0.06 if 0.5 <= t < 1.0 else 0.0

    return _simulate(steer_rate, lambda t: -3.0 * float(_smooth_pulse(np.array(t), 3.0, 6.0)), 7.0, 20.0)


def weave_accelerating():
    """A weave (steer sine, 0.5 Hz) while accelerating at 1.5 m/s^2 from 15 m/s."""

    def steer_rate(t):
        return 0.16 * np.cos(np.pi * (t - 1.0)) if 1.0 <= t < 7.0 else 0.0

    return _simulate(steer_rate, lambda t: 1.5 if t >= 0.5 else 0.0, 8.0, 15.0)


DRIVES = {"double-lane-change": double_lane_change, "braking-in-a-turn": braking_in_a_turn, "weave-accelerating": weave_accelerating}
