"""Where the guarantee holds: pointwise maps of c1 and c5 and the slips where they stay positive."""

from __future__ import annotations

import numpy as np

from vestim.analysis.stability.envelope import Envelope
from vestim.analysis.stability.jacobian_bounds import force_jacobians
from vestim.analysis.stability.operating_points import operating_points
from vestim.physics.model import LOW_SPEED, kernel_parameters
from vestim.physics.params import Vehicle

#: Grid of the certified-region maps: slip ratio, slip angle [rad], points per axis.
REGION_SLIP_RATIO = (-0.5, 0.5)
REGION_SLIP_ANGLE = (-0.45, 0.45)
REGION_POINTS = 121
REGION_SPEEDS = 40


def certified_region(vehicle: Vehicle, envelope: Envelope) -> dict:
    """Pointwise ``c1 = -dFx/dvx`` over slip ratio x speed and ``c5 = -dFy/dvy`` over slip angle x speed.

    Straight-ahead points (no steer, mu = the vehicle's nominal friction); all four wheels at the
    same slip ratio for the first map, both axles at the same slip angle for the second.
    """
    params = kernel_parameters(vehicle)
    speeds = np.linspace(max(2.0 * LOW_SPEED, 0.5 * envelope.speed[0]), 1.25 * envelope.speed[1], REGION_SPEEDS)
    slips = np.linspace(*REGION_SLIP_RATIO, REGION_POINTS)
    angles = np.linspace(*REGION_SLIP_ANGLE, REGION_POINTS)
    maps = {}
    for name, axis in (("c1", slips), ("c5", angles)):
        speed, coordinate = (grid.ravel() for grid in np.meshgrid(speeds, axis, indexing="ij"))
        zero = np.zeros_like(speed)
        count = speed.size
        if name == "c1":
            slip = np.repeat(coordinate[:, None], 4, axis=1)
            states, rows = operating_points(vehicle, speed, zero, zero, zero, slip, np.full((count, 4), vehicle.nominal_mu))
        else:
            states, rows = operating_points(vehicle, speed, zero, coordinate, coordinate, np.zeros((count, 4)), np.full((count, 4), vehicle.nominal_mu))
        jacobians = np.empty((count, 3, 3))
        force_jacobians(params.vehicle, params.tyre, states, rows, jacobians)
        index = 0 if name == "c1" else 1
        maps[name] = (-jacobians[:, index, index]).reshape(speeds.size, axis.size)
    mid = speeds.size // 2
    return {
        "speeds": speeds.tolist(),
        "slip_ratio": slips.tolist(),
        "slip_angle": angles.tolist(),
        "c1_map": maps["c1"].tolist(),
        "c5_map": maps["c5"].tolist(),
        "c1_positive_slip_ratio": _positive_interval(maps["c1"][mid], slips),
        "c5_positive_slip_angle": _positive_interval(maps["c5"][mid], angles),
        "at_speed": float(speeds[mid]),
    }


def _positive_interval(values: np.ndarray, axis: np.ndarray) -> list[float] | None:
    """The stretch of ``axis`` around its middle where ``values`` (one row of a map) stay positive."""
    positive = values > 0.0
    if not positive[axis.size // 2]:
        return None
    left = right = axis.size // 2
    while left > 0 and positive[left - 1]:
        left -= 1
    while right < axis.size - 1 and positive[right + 1]:
        right += 1
    return [float(axis[left]), float(axis[right])]
