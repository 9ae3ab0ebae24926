"""Kalman filter building blocks, compiled, shared by the EKF and the UKF.

Generic over the model: they take matrices, vectors and sigma points, never the vehicle.
The vehicle filters (:mod:`vestim.estimators.ekf`, :mod:`vestim.estimators.ukf`) compose
them with the one model; the tests compose them with a linear model.  Textbook names:
``x`` state, ``P`` covariance, ``F`` state Jacobian, ``H`` measurement Jacobian, ``Q``,
``R`` noise covariances, ``z`` measurement, ``K`` gain.

The blocks the vehicle filters use allocate nothing: they write into arrays the caller owns
(a workspace per filter, :func:`joseph_workspace`, :func:`ukf_update_workspace`) through the
loops of :mod:`vestim.estimators.small_linalg`, and are inlined into the filters' cycles.
:func:`ekf_predict` and :func:`ekf_update` are the same two EKF steps written with numpy's
operators: the linear single-track baseline (:mod:`vestim.estimators.linear_kf`) runs on
them, and the tests hold the compiled EKF cycle against them.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from vestim.estimators.small_linalg import add_in_place, cholesky_lower, multiply, multiply_transposed, spd_inverse, symmetrize


@njit(cache=True)
def ekf_predict(x_next, F, P, Q):
    """Covariance prediction ``P = F P F^T + Q`` in place; ``x`` becomes ``x_next`` (numpy form)."""
    P[:, :] = F @ P @ F.T + Q  # P = F P F' + Q
    symmetrize(P)
    return x_next.copy()


@njit(cache=True)
def ekf_update(x, P, z, hx, H, R):
    """Measurement update in Joseph form; returns the new ``x``, ``P`` updated in place (numpy form).

    ``hx`` is the predicted measurement h(x), ``H`` its Jacobian.
    """
    y = z - hx  # innovation
    S = H @ P @ H.T + R  # innovation covariance
    K = P @ H.T @ np.linalg.inv(S)  # gain
    x_new = x + K @ y
    identity_minus = np.eye(x.shape[0]) - K @ H
    P[:, :] = identity_minus @ P @ identity_minus.T + K @ R @ K.T  # Joseph form: stays symmetric positive definite
    symmetrize(P)
    return x_new


@njit(cache=True, inline="always")
def covariance_predict(F, P, Q, scale, FP):
    """``P = F P F^T + scale Q`` in place, symmetrized; ``FP`` is scratch of P's shape."""
    multiply(F, P, FP)
    multiply_transposed(FP, F, P)  # P = F P F'
    add_in_place(P, Q, scale)  # ... + Q
    symmetrize(P)


#: The scratch of :func:`joseph_update` (a namedtuple: numba takes it as a tuple of arrays).
JosephWork = namedtuple("JosephWork", "HP S S_inverse factor PHt K KR A product")
#: The scratch of :func:`ukf_update`.
UkfUpdateWork = namedtuple("UkfUpdateWork", "zp S S_inverse factor Pxz K SKt KSKt")


@njit(cache=True)
def joseph_workspace(n, m):
    """Scratch of :func:`joseph_update` for ``n`` states and ``m`` measurements: HP, S, S^-1, a factor, P H', K, K R, I - K H, and an (n, n) product."""
    return JosephWork(
        np.zeros((m, n)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, m)),
        np.zeros((n, n)), np.zeros((n, n)),
    )  # fmt: skip


@njit(cache=True, inline="always")
def joseph_update(x, P, z, hx, H, R, work):
    """Measurement update in Joseph form, ``x`` and ``P`` in place (``work``: :func:`joseph_workspace`).

    ``hx`` is the predicted measurement h(x), ``H`` its Jacobian.
    """
    HP, S, S_inverse, factor, PHt, K, KR, A, product = work
    multiply(H, P, HP)
    multiply_transposed(HP, H, S)
    add_in_place(S, R, 1.0)  # S = H P H' + R
    multiply_transposed(P, H, PHt)
    spd_inverse(S, factor, S_inverse)
    multiply(PHt, S_inverse, K)  # K = P H' S^-1
    for i in range(x.shape[0]):  # x = x + K (z - h(x))
        correction = 0.0
        for j in range(z.shape[0]):
            correction += K[i, j] * (z[j] - hx[j])
        x[i] = x[i] + correction
    multiply(K, H, A)
    for i in range(x.shape[0]):  # A = I - K H
        for j in range(x.shape[0]):
            A[i, j] = (1.0 if i == j else 0.0) - A[i, j]
    multiply(A, P, product)
    multiply_transposed(product, A, P)  # P = A P A' ...
    multiply(K, R, KR)
    multiply_transposed(KR, K, product)
    add_in_place(P, product, 1.0)  # ... + K R K' (Joseph form: stays symmetric positive definite)
    symmetrize(P)


@njit(cache=True)
def merwe_weights(n, alpha, beta, kappa):
    """Van der Merwe's scaled sigma-point weights ``(Wm, Wc, lambda)`` for ``2n + 1`` points."""
    lam = alpha * alpha * (n + kappa) - n
    Wm = np.full(2 * n + 1, 0.5 / (n + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (n + lam)
    Wc[0] = lam / (n + lam) + (1.0 - alpha * alpha + beta)
    return Wm, Wc, lam


@njit(cache=True, inline="always")
def merwe_sigma_points(x, P, lam, factor, sigmas):
    """Sigma points of (x, P) into ``sigmas`` (2n + 1, n): x, x + U_i, x - U_i, U the upper Cholesky factor of (n + lambda) P.

    ``factor`` is (n, n) scratch; P must be positive definite (the filters check it first).
    """
    n = x.shape[0]
    cholesky_lower(P.T, factor, n + lam)  # from P's upper triangle; its columns are U's rows
    for j in range(n):
        sigmas[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            sigmas[i + 1, j] = x[j] + factor[j, i]
            sigmas[n + i + 1, j] = x[j] - factor[j, i]


@njit(cache=True, inline="always")
def unscented_transform(points, Wm, Wc, noise, noise_scale, mean, covariance):
    """Weighted mean and covariance of ``points`` (rows), plus ``noise_scale`` noise, into ``mean`` and ``covariance``."""
    count, size = points.shape
    for j in range(size):
        total = 0.0
        for i in range(count):
            total += Wm[i] * points[i, j]
        mean[j] = total
    for a in range(size):
        for b in range(size):
            total = 0.0
            for i in range(count):
                total += (points[i, a] - mean[a]) * (Wc[i] * (points[i, b] - mean[b]))
            covariance[a, b] = total + noise[a, b] * noise_scale


@njit(cache=True)
def ukf_update_workspace(n, m):
    """Scratch of :func:`ukf_update` for ``n`` states and ``m`` measurements: z_pred, S, S^-1, a factor, Pxz, K, S K', K S K'."""
    return UkfUpdateWork(np.zeros(m), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((n, m)), np.zeros((n, m)), np.zeros((m, n)), np.zeros((n, n)))


@njit(cache=True, inline="always")
def ukf_update(x, P, sigmas_f, sigmas_h, Wm, Wc, z, R, work):
    """UKF measurement update from the propagated sigma points and their measurements: x, P in place (``P - K S K^T``).

    ``work``: :func:`ukf_update_workspace`.
    """
    zp, S, S_inverse, factor, Pxz, K, SKt, KSKt = work
    unscented_transform(sigmas_h, Wm, Wc, R, 1.0, zp, S)  # predicted measurement and its covariance
    for a in range(x.shape[0]):
        for b in range(zp.shape[0]):
            total = 0.0
            for i in range(sigmas_f.shape[0]):
                total += Wc[i] * ((sigmas_f[i, a] - x[a]) * (sigmas_h[i, b] - zp[b]))  # cross covariance
            Pxz[a, b] = total
    spd_inverse(S, factor, S_inverse)
    multiply(Pxz, S_inverse, K)  # gain
    for i in range(x.shape[0]):
        correction = 0.0
        for j in range(zp.shape[0]):
            correction += K[i, j] * (z[j] - zp[j])
        x[i] = x[i] + correction
    multiply_transposed(S, K, SKt)
    multiply(K, SKt, KSKt)
    add_in_place(P, KSKt, -1.0)  # P - K S K'
