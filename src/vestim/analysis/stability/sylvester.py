"""The matrix Q of eq 59, Sylvester's criterion on it, and the gain bounds it gives (k_r_min, eq 62)."""

from __future__ import annotations

import math

import numpy as np


def q_matrix(c: np.ndarray, k_x: float, k_y: float, k_rr: float) -> np.ndarray:
    """Q of eq 59."""
    return np.array(
        [
            [-k_x * c[0], 0.5 * (k_x * c[1] + k_y * c[3]), 0.5 * (k_x * c[2] + c[6])],
            [0.5 * (k_x * c[1] + k_y * c[3]), -k_y * c[4], 0.5 * (k_y * c[5] + c[7])],
            [0.5 * (k_x * c[2] + c[6]), 0.5 * (k_y * c[5] + c[7]), c[8] - k_rr],
        ]
    )


def leading_minors(q: np.ndarray) -> tuple[float, float, float]:
    """Leading principal minors of a 3x3 matrix."""
    return (float(q[0, 0]), float(q[0, 0] * q[1, 1] - q[0, 1] * q[1, 0]), float(np.linalg.det(q)))


def is_negative_definite(minors) -> bool:
    """Sylvester's criterion for negative definiteness: M1 < 0, M2 > 0, M3 < 0."""
    return minors[0] < 0.0 and minors[1] > 0.0 and minors[2] < 0.0


def smallest_k_rr(q: np.ndarray, c9: float) -> float | None:
    """Smallest ``k_rr`` making Q negative definite; None if ``M1 < 0 < M2`` fails (no k_r helps).

    ``det(Q) = Q33 M2 + det(Q with Q33 = 0)`` (cofactor expansion) is affine in
    ``Q33 = c9 - k_rr``, so ``det(Q) < 0`` iff ``k_rr > c9 + det(Q with Q33 = 0) / M2``.
    """
    minor_1, minor_2, _ = leading_minors(q)
    if not (minor_1 < 0.0 and minor_2 > 0.0):
        return None
    without = q.copy()
    without[2, 2] = 0.0
    return float(c9 + np.linalg.det(without) / minor_2)


def k_y_interval(c: np.ndarray, k_x: float) -> tuple[float, float] | None:
    """The ``k_y`` with ``M2 > 0`` (eq 60 solved correctly), or None if there is none.

    ``M2 = k_x c1 k_y c5 - (k_x c2 + k_y c4)^2 / 4 > 0`` holds between the roots
    ``k_x / c4^2 * ((2 c1 c5 - c2 c4) -/+ 2 sqrt(c1 c5 (c1 c5 - c2 c4)))``.
    """
    c1, c2, c4, c5 = c[0], c[1], c[3], c[4]
    if c1 <= 0.0 or c5 <= 0.0:
        return None
    if c4 == 0.0:
        return (k_x * c2**2 / (4.0 * c1 * c5), math.inf)
    discriminant = c1 * c5 * (c1 * c5 - c2 * c4)
    if discriminant <= 0.0:
        return None
    centre = 2.0 * c1 * c5 - c2 * c4
    half_width = 2.0 * math.sqrt(discriminant)
    return (k_x * (centre - half_width) / c4**2, k_x * (centre + half_width) / c4**2)


def k_y_paper_bound(c: np.ndarray, k_x: float) -> float | None:
    """Eq 62 exactly as printed (it asks for M2 < 0 and has a sign typo; kept for comparison)."""
    c1, c2, c4, c5 = c[0], c[1], c[3], c[4]
    if c4 == 0.0:
        return None
    inside = ((c2 * c4 + 2.0 * c1 * c5) / c4) ** 2 - c2**2
    if inside < 0.0:
        return None
    return float(k_x / c4 * (math.sqrt(inside) - (c2 * c4 - 2.0 * c1 * c5) / c4))
