"""Invariants of the truth plant: symmetry, the linear single-track limit, energy, step size."""

import numpy as np
import pytest
from conftest import custom_scenario

from vestim.layout import STATE_SIZE, WHEEL_COUNT
from vestim.physics.model import TYRE_SIZE, kernel_parameters
from vestim.physics.tyre import TyreCurve
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS


def _run(scenario, dt=1e-4, **kwargs):
    return run_scenario(scenario, dt=dt, **kwargs).columns


def test_mirror_symmetry(vehicle):
    """Steer -> -steer with left and right swapped gives vy and r mirrored, vx unchanged."""
    steer = lambda t: np.deg2rad(2.0) * np.sin(2 * np.pi * t / 2.5) * (t < 5.0)  # noqa: E731
    torque = lambda t: np.column_stack([-300.0 * (t > 1)] * 2 + [-100.0 * (t > 1)] * 2) * np.array([1.0, 0.6, 1.0, 0.6])  # noqa: E731
    mu = lambda t: np.column_stack([np.ones_like(t), 0.7 + 0 * t, np.ones_like(t), 0.7 + 0 * t])  # noqa: E731
    swap = [1, 0, 3, 2]
    left = custom_scenario("left", 6.0, steer=steer, torque=torque, mu=mu)
    right = custom_scenario(
        "right", 6.0, steer=lambda t: -steer(t), torque=lambda t: torque(t)[:, swap], mu=lambda t: mu(t)[:, swap]
    )
    a, b = _run(left), _run(right)
    assert np.abs(a["yaw_rate"]).max() > 0.1  # the manoeuvre really turns
    scale = {"vx": 20.0, "vy": np.abs(a["vy"]).max(), "yaw_rate": np.abs(a["yaw_rate"]).max()}
    assert np.abs(a["vx"] - b["vx"]).max() < 1e-10 * scale["vx"]
    assert np.abs(a["vy"] + b["vy"]).max() < 1e-10 * scale["vy"]
    assert np.abs(a["yaw_rate"] + b["yaw_rate"]).max() < 1e-10 * scale["yaw_rate"]
    assert np.abs(a["ay"] + b["ay"]).max() < 1e-9
    for wheel, mirrored in (("fl", "fr"), ("rl", "rr")):
        assert np.abs(a[f"omega_{wheel}"] - b[f"omega_{mirrored}"]).max() < 1e-9


def test_straight_symmetric_braking_gives_no_yaw():
    braking = custom_scenario("brake", 3.0, torque=lambda t: np.column_stack([-600.0 * (t > 0.5)] * 2 + [-300.0 * (t > 0.5)] * 2))
    c = _run(braking)
    assert c["ax"].min() < -3.0  # it really brakes
    assert np.abs(c["yaw_rate"]).max() == 0.0
    assert np.abs(c["vy"]).max() == 0.0


def test_steady_circle_matches_linear_single_track_gain(vehicle):
    """At small ay the yaw-rate gain is v / (L + K v^2), K from the axle cornering stiffnesses."""
    steer = 0.004  # rad
    circle = custom_scenario("circle", 8.0, steer=lambda t: steer * np.minimum(t / 0.5, 1.0))
    c = _run(circle, dt=1e-3)
    speed = c["vx"][-1]
    assert abs(c["ay"][-1]) < 1.0  # small lateral acceleration, linear tyre range
    gravity = 9.80665
    length = vehicle.wheelbase
    load_front = vehicle.mass * gravity * vehicle.lr / length  # axle loads
    load_rear = vehicle.mass * gravity * vehicle.lf / length
    stiffness_front = load_front * vehicle.tyre_front.lateral.slope_at_zero  # N/rad (sin(alpha) ~ alpha)
    stiffness_rear = load_rear * vehicle.tyre_rear.lateral.slope_at_zero
    understeer = vehicle.mass / length * (vehicle.lr / stiffness_front - vehicle.lf / stiffness_rear)
    linear_gain = speed / (length + understeer * speed**2)
    assert c["yaw_rate"][-1] / steer == pytest.approx(linear_gain, rel=0.05)
    # steady: the yaw rate settled
    assert abs(c["yaw_rate"][-1] - c["yaw_rate"][-1001]) < 1e-3 * abs(c["yaw_rate"][-1])


def test_understeer_from_a_stiffer_rear_axle_lowers_the_gain(vehicle):
    """Cross-check of the single-track comparison with K != 0: a stiffer rear tyre understeers."""
    stiff = vehicle.replace(
        tyre_rear=type(vehicle.tyre_rear)(
            longitudinal=vehicle.tyre_rear.longitudinal, lateral=TyreCurve(B=14.0, C=1.3, D=1.0, E=0.0)
        )
    )
    steer = 0.004
    circle = custom_scenario("circle", 8.0, steer=lambda t: steer * np.minimum(t / 0.5, 1.0))
    c = run_scenario(circle, stiff, dt=1e-3).columns
    speed = c["vx"][-1]
    length = stiff.wheelbase
    stiffness_front = stiff.mass * 9.80665 * stiff.lr / length * stiff.tyre_front.lateral.slope_at_zero
    stiffness_rear = stiff.mass * 9.80665 * stiff.lf / length * stiff.tyre_rear.lateral.slope_at_zero
    understeer = stiff.mass / length * (stiff.lr / stiffness_front - stiff.lf / stiffness_rear)
    assert understeer > 0.001
    assert c["yaw_rate"][-1] / steer == pytest.approx(speed / (length + understeer * speed**2), rel=0.05)


def test_coasting_never_gains_energy_or_speed(vehicle):
    rng = np.random.default_rng(7)
    amplitudes = rng.uniform(-0.05, 0.05, 4)
    periods = rng.uniform(0.8, 4.0, 4)
    steer = lambda t: sum(a * np.sin(2 * np.pi * t / p) for a, p in zip(amplitudes, periods))  # noqa: E731
    coast = custom_scenario("coast", 10.0, steer=steer, truth_initial=(25.0, 0.0, 0.0))
    c = _run(coast)
    assert np.abs(c["ay"]).max() > 2.0  # it really steers
    wheels = sum(c[f"omega_{w}"] ** 2 for w in ("fl", "fr", "rl", "rr"))
    energy = 0.5 * vehicle.mass * (c["vx"] ** 2 + c["vy"] ** 2) + 0.5 * vehicle.yaw_inertia * c["yaw_rate"] ** 2 + 0.5 * vehicle.wheel_inertia * wheels
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    speed = np.hypot(c["vx"], c["vy"])
    assert speed.max() <= 25.0 * (1 + 1e-12)
    assert speed[-1] < 25.0


def test_halving_the_step_changes_the_paper_states_little():
    # the observer is explicit Euler (first order) at the plant step: 2e-5 s is four times the paper's
    coarse = _run(SCENARIOS["paper"], dt=2e-5)
    fine = _run(SCENARIOS["paper"], dt=1e-5)
    for name in ("vx", "vy", "yaw_rate", "omega_fl", "omega_rr", "vx_hat", "vy_hat", "yaw_rate_hat"):
        scale = np.abs(fine[name]).max()
        assert np.abs(coarse[name] - fine[name]).max() < 1e-4 * scale, name


def test_rk4_plant_converges_at_fourth_order():
    """Truth states: the change from halving the step shrinks about 16x (RK4)."""
    runs = {dt: _run(SCENARIOS["paper"], dt=dt) for dt in (1e-3, 5e-4, 2.5e-4)}
    first = np.abs(runs[1e-3]["vy"] - runs[5e-4]["vy"]).max()
    second = np.abs(runs[5e-4]["vy"] - runs[2.5e-4]["vy"]).max()
    assert 8.0 < first / second < 32.0


def test_state_size_matches_kernel_layout(vehicle):
    assert STATE_SIZE == 7
    params = kernel_parameters(vehicle)
    assert params.tyre.shape == (TYRE_SIZE,) == (4 * 2 * WHEEL_COUNT + 13,)  # B, C, D, E of two curves per wheel; combined slip: a flag, 12 coefficients
