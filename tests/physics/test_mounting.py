"""Accelerations measured away from the CG: the rigid-body transfer against a body moved and differentiated numerically."""

import math

import numpy as np
import pytest

from vestim.constants import GRAVITY
from vestim.physics.mounting import acceleration_at_cg, yaw_acceleration


def test_transfer_to_the_cg_matches_a_differentiated_rigid_body():
    """A planar body on a curved path with varying yaw rate: the point's acceleration from its world trajectory, moved to the CG."""
    t = np.linspace(0.0, 4.0, 40001)
    h = t[1] - t[0]
    heading = 0.3 * t + 0.4 * np.sin(1.7 * t)  # psi(t)
    cg = np.stack([20.0 * t + 0.5 * t**2, 3.0 * np.sin(0.8 * t)], axis=1)  # world position of the CG
    point = np.array([1.2, -0.45])  # the accelerometers, body axes
    rotation = np.stack([np.stack([np.cos(heading), -np.sin(heading)], -1), np.stack([np.sin(heading), np.cos(heading)], -1)], -2)
    world_point = cg + rotation @ point

    def body(world_acceleration):
        return np.einsum("nji,nj->ni", rotation, world_acceleration)  # R^T a

    def second_derivative(path):
        return np.gradient(np.gradient(path, h, axis=0), h, axis=0)

    a_point, a_cg = body(second_derivative(world_point)), body(second_derivative(cg))
    yaw_rate = np.gradient(heading, h)
    moved = acceleration_at_cg(a_point[:, 0], a_point[:, 1], yaw_rate, np.gradient(yaw_rate, h), *point)
    inner = slice(10, -10)  # np.gradient is one-sided at the ends
    assert np.allclose(moved[0][inner], a_cg[inner, 0], atol=1e-4)
    assert np.allclose(moved[1][inner], a_cg[inner, 1], atol=1e-4)
    assert np.abs(a_point - a_cg).max() > 0.1  # the mounting matters in this motion


def test_at_the_cg_nothing_moves():
    rng = np.random.default_rng(2)
    ax, ay, r, r_dot = rng.normal(size=(4, 100))
    assert all(np.array_equal(a, b) for a, b in zip(acceleration_at_cg(ax, ay, r, r_dot, 0.0, 0.0), (ax, ay)))


def test_yaw_acceleration_of_a_noisy_yaw_rate():
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 10.0, 1e-3)
    truth = 0.4 * np.sin(2.0 * t)
    noisy = truth + rng.normal(0.0, 0.005, t.size)  # ESP-like yaw-rate noise
    estimate = yaw_acceleration(t, noisy)
    plain = np.gradient(noisy, t)
    error = estimate - 0.8 * np.cos(2.0 * t)
    assert np.sqrt(np.mean(error[100:-100] ** 2)) < 0.1 * np.sqrt(np.mean((plain - 0.8 * np.cos(2.0 * t))[100:-100] ** 2))
    assert np.abs(error[100:-100]).max() < 0.25
    noisy[500:510] = np.nan
    with_gap = yaw_acceleration(t, noisy)
    assert np.isnan(with_gap[500:510]).all() and np.isfinite(with_gap[:500]).all() and np.isfinite(with_gap[510:]).all()


@pytest.mark.parametrize("samples", [1, 2, 3, 4])
def test_short_logs(samples):
    t = np.arange(samples) * 0.01
    assert yaw_acceleration(t, 0.1 * t).shape == (samples,)


def test_a_turned_imu_is_turned_back_exactly():
    from vestim.physics.mounting import body_to_imu, imu_to_body, mounting_rotation

    rng = np.random.default_rng(5)
    ax, ay, r = rng.normal(0, 4, 200), rng.normal(0, 4, 200), rng.normal(0, 0.5, 200)
    for angles in ((0.0, 0.0, 0.0), (0.02, 0.05, 0.017), (-0.3, 0.4, 2.5), (0.0, 0.0, math.pi / 2)):
        rotation = mounting_rotation(*angles)
        assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-14) and np.linalg.det(rotation) == pytest.approx(1.0)
        fx, fy, fz, gyro = body_to_imu(ax, ay, r, *angles)
        assert np.allclose(np.sqrt(fx**2 + fy**2 + fz**2), np.sqrt(ax**2 + ay**2 + GRAVITY**2))  # a rotation keeps the specific force's length
        back = imu_to_body(fx, fy, gyro, *angles)
        for ours, truth in zip(back, (ax, ay, r)):
            assert np.allclose(ours, truth, rtol=0, atol=1e-12)


def test_pitch_leaks_gravity_into_ax_with_the_stated_sign_and_yaw_turns_ax_into_ay():
    from vestim.physics.mounting import body_to_imu

    fx, fy, _, _ = body_to_imu(np.zeros(1), np.zeros(1), np.zeros(1), 0.0, math.radians(3.0), 0.0)
    assert fx[0] == pytest.approx(-GRAVITY * math.sin(math.radians(3.0))) and fy[0] == pytest.approx(0.0, abs=1e-15)
    fx, fy, _, _ = body_to_imu(np.ones(1), np.zeros(1), np.zeros(1), 0.0, 0.0, math.radians(90.0))  # x of the IMU to the car's left
    assert fx[0] == pytest.approx(0.0, abs=1e-15) and fy[0] == pytest.approx(-1.0)  # forward acceleration is on the IMU's -y
    fx, fy, _, _ = body_to_imu(np.zeros(1), np.zeros(1), np.zeros(1), math.radians(2.0), 0.0, 0.0)
    assert fy[0] == pytest.approx(GRAVITY * math.sin(math.radians(2.0)))  # rolled right-side down: gravity on +y


def test_the_imu_table_takes_angles_and_refuses_a_tilt_beyond_45_deg():
    from vestim.errors import ParameterError
    from vestim.physics.params import ImuMounting

    assert ImuMounting(roll=0.01, pitch=0.05, yaw=-3.0).turned and not ImuMounting(x=1.0).turned
    for angles in ({"roll": 0.8}, {"pitch": -0.8}, {"yaw": 3.2}, {"roll": float("nan")}):
        with pytest.raises(ParameterError, match="angle in radians"):
            ImuMounting(**angles)
