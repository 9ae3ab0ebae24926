"""Wheel speeds a free-rolling wheel would show, for logs that have a reference vx but no wheel speeds.

Built on the model's own wheel kinematics (:func:`vestim.physics.model.wheel_centre_velocity`)
and wheel positions; used by :func:`vestim.pipeline.sources.load_log` for a column map's
``synthesize = "free-rolling"``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from vestim.layout import WHEEL_COUNT
from vestim.physics.model import WHEEL_RADIUS, WHEEL_STEER, kernel_parameters, wheel_centre_velocity
from vestim.physics.params import Vehicle


@njit(cache=True, error_model="numpy")
def free_rolling_wheel_speeds(vehicle, wheel, vx, yaw_rate, steer):
    """Spin rate [rad/s] of a free-rolling wheel at each sample, from a reference vx: ``(vx - r y_i) cos(delta_i) / R``.

    The first term of the wheel-frame velocity (:func:`wheel_frame_velocity`,
    ``V_x,i = (vx - r y_i) cos(delta_i) + (vy + r x_i) sin(delta_i)``): the second term, the
    wheel centre's lateral velocity ``vy + r x_i``, is dropped as a whole, as a log has a
    reference vx but its vy is never used (wheel speeds made from it would hand the
    estimators the answer they are scored on).  It is zero on the rear wheels.  ``vehicle``
    is the kernel array, ``steer`` the front road-wheel angle [rad] (ignored, even NaN, by a
    wheel that does not steer); ``vx``, ``yaw_rate``, ``steer``: float64 arrays of one length.
    """
    out = np.empty(vx.shape[0])
    steer_ratio = vehicle[WHEEL_STEER + wheel]
    for k in range(vx.shape[0]):
        v_body_x = wheel_centre_velocity(vehicle, wheel, vx[k], 0.0, yaw_rate[k])[0]
        out[k] = (v_body_x if steer_ratio == 0.0 else v_body_x * math.cos(steer_ratio * steer[k])) / vehicle[WHEEL_RADIUS]
    return out


def free_rolling_wheel_speed(vehicle: Vehicle, wheel_index: int, vx, yaw_rate, steer) -> np.ndarray:
    """Free-rolling spin rate [rad/s] of wheel ``wheel_index`` (fl, fr, rl, rr), flat: :func:`free_rolling_wheel_speeds`."""
    if not 0 <= wheel_index < WHEEL_COUNT:
        raise ValueError(f"wheel_index must be 0 .. {WHEEL_COUNT - 1}, got {wheel_index}")
    vx, yaw_rate, steer = np.broadcast_arrays(*(np.asarray(values, dtype=np.float64) for values in (vx, yaw_rate, steer)))
    return free_rolling_wheel_speeds(kernel_parameters(vehicle).vehicle, wheel_index, vx.ravel(), yaw_rate.ravel(), steer.ravel())
