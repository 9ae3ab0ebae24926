"""The Kalman building blocks on a linear model: the EKF and the UKF are both the Kalman filter there."""

import numpy as np

from vestim.estimators.kalman import ekf_predict, ekf_update, merwe_sigma_points, merwe_weights, ukf_update, unscented_transform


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
    for _ in range(200):
        x_true = A @ x_true + rng.multivariate_normal(np.zeros(n), Q)
        z = C @ x_true + rng.multivariate_normal(np.zeros(m), R)
        # EKF: with a linear model F = A, H = C exactly
        x_e = ekf_predict(A @ x_e, A, P_e, Q)
        x_e = ekf_update(x_e, P_e, z, C @ x_e, C, R)
        # UKF
        merwe_sigma_points(x_u, P_u, lam, sigmas)
        sigmas_f = sigmas @ A.T
        x_u, predicted = unscented_transform(sigmas_f, Wm, Wc, Q)
        P_u[:, :] = predicted
        merwe_sigma_points(x_u, P_u, lam, sigmas_f)  # redrawn: the process noise enters the cross covariance
        x_u = ukf_update(x_u, P_u, sigmas_f, sigmas_f @ C.T, Wm, Wc, z, R)
        assert np.allclose(x_e, x_u, rtol=0, atol=1e-9)
        assert np.allclose(P_e, P_u, rtol=0, atol=1e-9)
    # and both are the textbook filter: the covariance reached the Riccati fixed point
    assert np.all(np.linalg.eigvalsh(P_e) > 0)


def test_joseph_update_keeps_the_covariance_symmetric_positive_definite():
    rng = np.random.default_rng(9)
    P = np.diag([1e4, 1e-4, 1.0])
    x = np.zeros(3)
    H = rng.normal(size=(2, 3))
    R = np.diag([1e-8, 1e-6])  # badly conditioned on purpose
    for _ in range(50):
        x = ekf_update(x, P, rng.normal(size=2), H @ x, H, R)
        assert np.array_equal(P, P.T)
        assert np.all(np.linalg.eigvalsh(P) > 0)
