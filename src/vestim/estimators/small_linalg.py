"""Linear algebra on the Kalman filters' small matrices (3x3, 4x3, 4x4), into arrays the caller owns.

numpy's operators allocate a new array per product and call BLAS or LAPACK through a
wrapper: for a 3x3 product that costs more than the product.  These loops write into
preallocated arrays (a filter's workspace) and are inlined into the
filters' compiled cycles, so a Kalman cycle allocates nothing.  They are the textbook loops;
the filters' outputs equal those of the numpy forms they replace to rounding (within 1e-12,
``tests/estimators/test_small_linalg.py`` and the filters' tests).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def multiply(A, B, out):
    """``out = A B``."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            total = 0.0
            for k in range(A.shape[1]):
                total += A[i, k] * B[k, j]
            out[i, j] = total


@njit(cache=True, inline="always")
def multiply_transposed(A, B, out):
    """``out = A B^T``."""
    multiply(A, B.T, out)


@njit(cache=True, inline="always")
def add_in_place(A, B, scale):
    """``A += scale B``."""
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            A[i, j] += B[i, j] * scale


@njit(cache=True, inline="always")
def symmetrize(P):
    """``(P + P^T) / 2`` in place."""
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            mean = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = mean
            P[j, i] = mean


@njit(cache=True, inline="always")
def cholesky_lower(A, L, scale):
    """Lower Cholesky factor of ``scale A`` into ``L`` (from A's lower triangle); False if not positive definite or not finite."""
    n = A.shape[0]
    for j in range(n):
        diagonal = scale * A[j, j]
        for k in range(j):
            diagonal -= L[j, k] * L[j, k]
        if not diagonal > 0.0 or not math.isfinite(diagonal):
            return False
        L[j, j] = math.sqrt(diagonal)
        for i in range(j + 1, n):
            entry = scale * A[i, j]
            for k in range(j):
                entry -= L[i, k] * L[j, k]
            if not math.isfinite(entry):
                return False
            L[i, j] = entry / L[j, j]
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, inline="always")
def spd_inverse(S, L, out):
    """``out = S^-1`` of a symmetric positive definite ``S`` through its Cholesky factor (``L``: scratch); False if S is not positive definite."""
    n = S.shape[0]
    if not cholesky_lower(S, L, 1.0):
        for i in range(n):
            for j in range(n):
                out[i, j] = math.nan
        return False
    for column in range(n):  # solve L L^T out[:, column] = e_column
        for i in range(n):  # forward: L y = e
            value = 1.0 if i == column else 0.0
            for k in range(i):
                value -= L[i, k] * out[k, column]
            out[i, column] = value / L[i, i]
        for i in range(n - 1, -1, -1):  # back: L^T v = y
            value = out[i, column]
            for k in range(i + 1, n):
                value -= L[k, i] * out[k, column]
            out[i, column] = value / L[i, i]
    return True


__all__ = ["add_in_place", "cholesky_lower", "multiply", "multiply_transposed", "spd_inverse", "symmetrize"]
