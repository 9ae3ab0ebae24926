"""Kalman filter building blocks, compiled, shared by the EKF and the UKF.

Generic over the model: they take matrices, vectors and sigma points, never the vehicle.
The vehicle filters (:mod:`vestim.estimators.ekf`, :mod:`vestim.estimators.ukf`) compose
them with the one model; the tests compose them with a linear model.  Textbook names:
``x`` state, ``P`` covariance, ``F`` state Jacobian, ``H`` measurement Jacobian, ``Q``,
``R`` noise covariances, ``z`` measurement, ``K`` gain.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vestim.estimators.small_linalg import symmetrize


@njit(cache=True)
def ekf_predict(x_next, F, P, Q):
    """Covariance prediction ``P = F P F^T + Q`` in place; ``x`` becomes ``x_next``."""
    P[:, :] = F @ P @ F.T + Q  # P = F P F' + Q
    symmetrize(P)
    return x_next.copy()


@njit(cache=True)
def ekf_update(x, P, z, hx, H, R):
    """Measurement update in Joseph form; returns the new ``x``, ``P`` updated in place.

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


@njit(cache=True)
def merwe_weights(n, alpha, beta, kappa):
    """Van der Merwe's scaled sigma-point weights ``(Wm, Wc, lambda)`` for ``2n + 1`` points."""
    lam = alpha * alpha * (n + kappa) - n
    Wm = np.full(2 * n + 1, 0.5 / (n + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (n + lam)
    Wc[0] = lam / (n + lam) + (1.0 - alpha * alpha + beta)
    return Wm, Wc, lam


@njit(cache=True)
def merwe_sigma_points(x, P, lam, sigmas):
    """Sigma points into ``sigmas`` (2n + 1, n): ``x``, ``x + U_i``, ``x - U_i``, U = chol((n + lambda) P)^T rows."""
    n = x.shape[0]
    U = np.linalg.cholesky(((n + lam) * P).T).T  # upper Cholesky factor from P's upper triangle: its rows are the offsets
    sigmas[0] = x
    for i in range(n):
        sigmas[i + 1] = x + U[i]
        sigmas[n + i + 1] = x - U[i]


@njit(cache=True)
def unscented_transform(points, Wm, Wc, noise):
    """Weighted mean and covariance of ``points`` (rows), plus ``noise``."""
    mean = Wm @ points
    deviations = points - mean
    covariance = deviations.T @ (np.diag(Wc) @ deviations) + noise
    return mean, covariance


@njit(cache=True)
def ukf_update(x, P, sigmas_f, sigmas_h, Wm, Wc, z, R):
    """UKF measurement update from the propagated sigma points and their measurements.

    Returns the new ``x``; ``P`` updated in place (``P - K S K^T``).
    """
    zp, S = unscented_transform(sigmas_h, Wm, Wc, R)  # predicted measurement and its covariance
    Pxz = np.zeros((x.shape[0], zp.shape[0]))
    for i in range(sigmas_f.shape[0]):
        Pxz += Wc[i] * np.outer(sigmas_f[i] - x, sigmas_h[i] - zp)  # cross covariance
    K = Pxz @ np.linalg.inv(S)  # gain
    x_new = x + K @ (z - zp)
    P[:, :] = P - K @ (S @ K.T)  # P - K S K'
    return x_new
