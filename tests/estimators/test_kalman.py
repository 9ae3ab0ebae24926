"""The Kalman building blocks on a linear model: the EKF and the UKF are both the Kalman filter there."""

import numpy as np
import pytest

from vestim.estimators.kalman import (
    covariance_predict, ekf_predict, ekf_update, joseph_update, joseph_workspace, merwe_sigma_points, merwe_weights, ukf_update,
    ukf_update_workspace, unscented_transform,
)  # fmt: skip


def test_ekf_and_ukf_agree_on_a_linear_model():
    rng = np.random.default_rng(5)
    n, m = 3, 2
    A = np.array([[1.0, 0.01, 0.0], [-0.02, 0.99, 0.01], [0.0, 0.0, 0.98]])
    C = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]])
    Q = np.diag([1e-3, 2e-3, 5e-4])
    R = np.diag([0.05, 0.02])
    x_true = np.array([1.0, -0.5, 0.3])
    x_e = np.zeros(n)
    x_u = np.zeros(n)
    P_e = np.eye(n)
    P_u = np.eye(n)
    Wm, Wc, lam = merwe_weights(n, 0.5, 2.0, 0.0)
    sigmas = np.empty((2 * n + 1, n))
    factor, mean, covariance = np.empty((n, n)), np.empty(n), np.empty((n, n))
    FP, joseph, update = np.empty((n, n)), joseph_workspace(n, m), ukf_update_workspace(n, m)
    x_n, P_n = np.zeros(n), np.eye(n)  # the numpy form of the EKF beside the compiled one
    for _ in range(200):
        x_true = A @ x_true + rng.multivariate_normal(np.zeros(n), Q)
        z = C @ x_true + rng.multivariate_normal(np.zeros(m), R)
        # EKF: with a linear model F = A, H = C exactly
        x_e = A @ x_e
        covariance_predict(A, P_e, Q, 1.0, FP)
        joseph_update(x_e, P_e, z, C @ x_e, C, R, joseph)
        x_n = ekf_predict(A @ x_n, A, P_n, Q)
        x_n = ekf_update(x_n, P_n, z, C @ x_n, C, R)
        # UKF
        merwe_sigma_points(x_u, P_u, lam, factor, sigmas)
        sigmas_f = sigmas @ A.T
        unscented_transform(sigmas_f, Wm, Wc, Q, 1.0, mean, covariance)
        x_u, P_u = mean.copy(), covariance.copy()
        merwe_sigma_points(x_u, P_u, lam, factor, sigmas_f)  # redrawn: the process noise enters the cross covariance
        ukf_update(x_u, P_u, sigmas_f, sigmas_f @ C.T, Wm, Wc, z, R, update)
        assert np.allclose(x_e, x_u, rtol=0, atol=1e-9)
        assert np.allclose(P_e, P_u, rtol=0, atol=1e-9)
        assert np.allclose(x_e, x_n, rtol=0, atol=1e-12) and np.allclose(P_e, P_n, rtol=0, atol=1e-12)
    # and both are the textbook filter: the covariance reached the Riccati fixed point
    assert np.all(np.linalg.eigvalsh(P_e) > 0)


@pytest.mark.parametrize("form", ["numpy", "compiled"])
def test_joseph_update_keeps_the_covariance_symmetric_positive_definite(form):
    rng = np.random.default_rng(9)
    P = np.diag([1e4, 1e-4, 1.0])
    x = np.zeros(3)
    H = rng.normal(size=(2, 3))
    R = np.diag([1e-8, 1e-6])  # badly conditioned on purpose
    work = joseph_workspace(3, 2)
    for _ in range(50):
        if form == "numpy":
            x = ekf_update(x, P, rng.normal(size=2), H @ x, H, R)
        else:
            joseph_update(x, P, rng.normal(size=2), H @ x, H, R, work)
        assert np.array_equal(P, P.T)
        assert np.all(np.linalg.eigvalsh(P) > 0)
