"""The error constants c1..c9 of eqs 55-57 as bounds of the force model's Jacobian, and their check.

With ``x~ = x - x_hat`` the force error is, by the mean-value theorem, ``F(x) - F(x - x~) = J x~``
with ``J = dF/d(vx, vy, r)`` somewhere on the segment between ``x`` and ``x_hat``: the tightest
constants bound the Jacobian's entries over the envelope widened by the error box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from vestim.analysis.stability.envelope import Envelope
from vestim.analysis.stability.operating_points import sample_errors, sample_operating_points
from vestim.estimators.smo_equations import estimated_forces
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import Vehicle

#: Central-difference steps of the Jacobian: m/s for vx, vy; rad/s for r.
JACOBIAN_STEP_VELOCITY = 1e-5
JACOBIAN_STEP_YAW_RATE = 1e-6


@njit(cache=True, error_model="numpy")
def force_jacobians(vehicle, tyre, points, rows, out):
    """Central-difference Jacobians of ``(Fx, Fy, Mz)`` w.r.t. ``(vx, vy, r)`` into ``out`` (n, 3, 3)."""
    unit = unit_scratch()
    shifted = np.empty(3)
    steps = (JACOBIAN_STEP_VELOCITY, JACOBIAN_STEP_VELOCITY, JACOBIAN_STEP_YAW_RATE)
    for k in range(points.shape[0]):
        for column in range(3):
            for i in range(3):
                shifted[i] = points[k, i]
            shifted[column] = points[k, column] + steps[column]
            plus = estimated_forces(vehicle, tyre, shifted, rows[k], unit)
            shifted[column] = points[k, column] - steps[column]
            minus = estimated_forces(vehicle, tyre, shifted, rows[k], unit)
            for i in range(3):
                out[k, i, column] = (plus[i] - minus[i]) / (2.0 * steps[column])


@njit(cache=True, error_model="numpy")
def _force_errors(vehicle, tyre, truth, estimates, rows, out):
    """Exact ``F(x) - F(x_hat)`` for each pair into ``out`` (n, 3)."""
    unit = unit_scratch()
    for k in range(truth.shape[0]):
        exact = estimated_forces(vehicle, tyre, truth[k], rows[k], unit)
        estimated = estimated_forces(vehicle, tyre, estimates[k], rows[k], unit)
        for i in range(3):
            out[k, i] = exact[i] - estimated[i]


def error_constants(vehicle: Vehicle, envelope: Envelope) -> np.ndarray:
    """The tightest c1..c9 of eqs 55-57 over the sampled envelope widened by the error box.

    ``c1 = min(-dFx/dvx)``, ``c2 = max|dFx/dvy|``, ``c3 = max|dFx/dr|``, ``c4 = max|dFy/dvx|``,
    ``c5 = min(-dFy/dvy)``, ``c6 = max|dFy/dr|``, ``c7 = max|dMz/dvx|/Iz``, ``c8 = max|dMz/dvy|/Iz``,
    ``c9 = max(dMz/dr)/Iz`` (which may be negative: yaw damping).
    """
    rng = np.random.default_rng(envelope.seed)
    states, rows = sample_operating_points(vehicle, envelope, envelope.points, rng)
    points = states + sample_errors(envelope, envelope.points, rng)  # where the mean-value Jacobian may sit
    points = np.vstack((states, points))
    rows = np.vstack((rows, rows))
    params = kernel_parameters(vehicle)
    jacobians = np.empty((points.shape[0], 3, 3))
    force_jacobians(params.vehicle, params.tyre, points, rows, jacobians)
    inertia = vehicle.yaw_inertia
    return np.array(
        [
            np.min(-jacobians[:, 0, 0]),
            np.max(np.abs(jacobians[:, 0, 1])),
            np.max(np.abs(jacobians[:, 0, 2])),
            np.max(np.abs(jacobians[:, 1, 0])),
            np.min(-jacobians[:, 1, 1]),
            np.max(np.abs(jacobians[:, 1, 2])),
            np.max(np.abs(jacobians[:, 2, 0])) / inertia,
            np.max(np.abs(jacobians[:, 2, 1])) / inertia,
            np.max(jacobians[:, 2, 2]) / inertia,
        ]
    )


@dataclass(frozen=True)
class ConstantsCheck:
    """Independent check of eqs 55-57 on random (state, error) pairs."""

    pairs: int  # pairs tried
    holds: tuple[float, float, float]  # fraction of pairs satisfying eq 55, 56, 57
    largest_force_error: tuple[float, float]  # N, max |Fx - Fx_hat|, max |Fy - Fy_hat| seen


def check_constants(vehicle: Vehicle, envelope: Envelope, constants: np.ndarray, pairs: int = 20000) -> ConstantsCheck:
    """Check eqs 55-57 with ``constants`` on ``pairs`` fresh random pairs (exact force errors)."""
    rng = np.random.default_rng(envelope.seed + 1)
    states, rows = sample_operating_points(vehicle, envelope, pairs, rng)
    errors = sample_errors(envelope, pairs, rng)
    params = kernel_parameters(vehicle)
    force_errors = np.empty((pairs, 3))
    _force_errors(params.vehicle, params.tyre, states, states - errors, rows, force_errors)
    c = constants
    ex, ey, er = np.abs(errors[:, 0]), np.abs(errors[:, 1]), np.abs(errors[:, 2])
    slack = 1e-9 * (1.0 + np.abs(force_errors) * np.abs(errors)).max(axis=1)
    holds_55 = force_errors[:, 0] * errors[:, 0] <= -c[0] * ex**2 + c[1] * ex * ey + c[2] * ex * er + slack
    holds_56 = force_errors[:, 1] * errors[:, 1] <= c[3] * ey * ex - c[4] * ey**2 + c[5] * ey * er + slack
    holds_57 = errors[:, 2] * force_errors[:, 2] / vehicle.yaw_inertia <= c[6] * ex * er + c[7] * ey * er + c[8] * er**2 + slack
    return ConstantsCheck(
        pairs=pairs,
        holds=(float(holds_55.mean()), float(holds_56.mean()), float(holds_57.mean())),
        largest_force_error=(float(np.abs(force_errors[:, 0]).max()), float(np.abs(force_errors[:, 1]).max())),
    )
