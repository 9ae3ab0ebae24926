"""The edge-of-envelope scenarios do what their names say, and the plant stays finite through them."""

import numpy as np
import pytest

from vestim.physics.params import default_vehicle
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

EDGE = [name for name, scenario in SCENARIOS.items() if scenario.condition is not None]
RADIUS = default_vehicle().wheel_radius
WHEELS = ("fl", "fr", "rl", "rr")


@pytest.fixture(scope="module")
def runs():
    return {name: run_scenario(SCENARIOS[name], dt=1e-4).columns for name in EDGE}


def _during(c, start, end, name):
    return c[name][(c["t"] >= start) & (c["t"] < end)]


def test_the_edge_scenarios_are_listed():
    assert set(EDGE) == {"standstill-start", "standstill-stop", "reverse", "locked-wheel", "wheel-spin", "low-speed-steer"}
    for name in EDGE:
        start, end = SCENARIOS[name].condition
        assert 0.0 <= start < end < SCENARIOS[name].duration


@pytest.mark.parametrize("name", EDGE)
def test_everything_stays_finite(runs, name):
    for column, values in runs[name].items():
        assert np.isfinite(values).all(), column


def test_standing_then_pulling_away(runs):
    c = runs["standstill-start"]
    assert np.abs(_during(c, 0.0, 1.0, "vx")).max() < 1e-9
    assert c["vx"].min() > -1e-6 and c["vx"][-1] > 10.0
    for wheel in WHEELS:
        assert c[f"omega_{wheel}"].min() > -1e-6


def test_braking_to_a_stop_holds_the_car_instead_of_reversing_it(runs):
    c = runs["standstill-stop"]
    assert np.abs(_during(c, 4.5, 7.0, "vx")).max() < 0.01
    assert c["vx"].min() > -0.01
    for wheel in WHEELS:
        assert _during(c, 4.5, 7.0, f"omega_{wheel}").min() > -0.05
        assert _during(c, 1.5, 3.0, f"brake_{wheel}").min() > 300.0
    assert c["vx"][-1] > 2.0  # and pulls away again


def test_reversing(runs):
    c = runs["reverse"]
    assert _during(c, 1.0, 4.5, "vx").max() < 0.0
    assert c["vx"].min() < -3.5
    assert np.abs(_during(c, 2.5, 4.5, "vy")).max() > 0.1  # the steering sweep moves the car sideways
    assert c["vx"][-1] > 4.0


def test_a_wheel_locks_and_rolls_again(runs):
    c = runs["locked-wheel"]
    locked = _during(c, 1.5, 2.45, "omega_fl")
    assert locked.max() < 1.0  # locked (a stopped wheel at > 15 m/s)
    assert _during(c, 1.5, 2.45, "omega_fr").min() > 30.0  # the others roll
    rolling = _during(c, 3.0, 8.0, "omega_fl") * RADIUS
    assert np.abs(rolling / _during(c, 3.0, 8.0, "vx") - 1.0).max() < 0.05


def test_the_driven_wheels_spin_and_grip_again(runs):
    c = runs["wheel-spin"]
    slip = (_during(c, 1.5, 2.0, "omega_fl") * RADIUS - _during(c, 1.5, 2.0, "vx")) / _during(c, 1.5, 2.0, "vx")
    assert slip.min() > 1.0  # the wheel turns more than twice as fast as it rolls
    later = (_during(c, 3.0, 8.0, "omega_fl") * RADIUS - _during(c, 3.0, 8.0, "vx")) / _during(c, 3.0, 8.0, "vx")
    assert np.abs(later).max() < 0.05


def test_low_speed_steering_follows_the_kinematic_single_track(runs):
    vehicle = default_vehicle()
    c = runs["low-speed-steer"]
    steer = _during(c, 2.0, 5.0, "steer")
    assert steer.min() == pytest.approx(0.5)
    vx = _during(c, 2.0, 5.0, "vx")
    kinematic_yaw_rate = vx * np.tan(steer) / vehicle.wheelbase  # no slip: Ackermann geometry
    assert np.abs(_during(c, 2.0, 5.0, "yaw_rate") / kinematic_yaw_rate - 1.0).max() < 0.1
    # the rear axle rolls without sliding: the CG's lateral velocity is r * lr
    assert np.abs(_during(c, 2.0, 5.0, "vy") / (kinematic_yaw_rate * vehicle.lr) - 1.0).max() < 0.15


# --- scenario files ---

EXAMPLE = __import__("pathlib").Path(__file__).resolve().parents[2] / "examples" / "scenarios" / "split_brake_turn.toml"


def test_a_scenario_file_gives_its_inputs_at_the_breakpoints_and_linear_between():
    from vestim.layout import IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE
    from vestim.simulation.scenario_files import get_scenario

    scenario = get_scenario(str(EXAMPLE))
    assert (scenario.name, scenario.duration, scenario.truth_initial, scenario.observer_initial, scenario.condition) == (
        "split-brake-turn", 8.0, (20.0, 0.0, 0.0), (18.0, 0.0, 0.0), (2.0, 5.0)
    )
    table = scenario.inputs(np.array([0.0, 2.1, 3.0, 4.0, 7.0, 100.0]))
    assert table[:, IN_BRAKE].tolist() == pytest.approx([0.0, 250.0, 500.0, 500.0, 0.0, 0.0])
    assert table[:, IN_BRAKE + 2].tolist() == pytest.approx([0.0, 100.0, 200.0, 200.0, 0.0, 0.0])
    assert table[:, IN_STEER].tolist() == pytest.approx([0.0, 0.0, 0.01, 0.01, 0.0, 0.0])
    assert table[:, IN_MU : IN_MU + 4].tolist() == [[1.0, 0.4, 1.0, 0.4]] * 6
    assert np.all(table[:, IN_TORQUE : IN_TORQUE + 4] == 0.0)
    c = run_scenario(scenario, dt=1e-4).columns
    assert np.isfinite(c["vx_hat"]).all() and abs(c["vx_hat"][-1] - c["vx"][-1]) < 0.05


@pytest.mark.parametrize(
    "text, message",
    [
        ("truth_initial = [1, 0, 0]\n", "missing key 'duration'"),
        ("duration = 5\n", "missing key 'truth_initial'"),
        ("duration = -1\ntruth_initial = [1, 0, 0]\n", "duration must be a finite number in"),
        ("duration = 5\ntruth_initial = [1, 0]\n", "truth_initial must be [vx, vy, yaw_rate]"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\nspeed = 3\n", "unknown key 'speed'"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\n[inputs]\nt = [0, 1]\nsteer = [0, 0, 1]\n", "inputs.steer has 3 values, inputs.t has 2"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\n[inputs]\nt = [0, 2, 1]\n", "inputs.t must start at 0 and increase strictly"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\n[inputs]\nbrake_rear = -5\n", "inputs.brake_rear must be a finite number in [0, 20000]"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\n[inputs]\nmu_left = 0.5\nmu_fl = 0.4\n", "both set the same wheel"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\n[inputs]\nthrottle = 1\n", "unknown input 'inputs.throttle'"),
        ("duration = 5\ntruth_initial = [1, 0, 0]\ncondition = [3, 2]\n", "condition: end must be after start"),
        ("duration = 5\ntruth_initial = [1, 0, 'fast']\n", "truth_initial[2] must be a finite number"),
        ("duration = 5\ntruth_initial = [1, 0, 0\n", "not valid TOML"),
    ],
)
def test_a_bad_scenario_file_is_a_one_line_error_naming_file_and_key(tmp_path, text, message):
    from vestim.errors import InputError
    from vestim.simulation.scenario_files import load_scenario_file

    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as error:
        load_scenario_file(path)
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value) and "\n" not in str(error.value)


def test_vestim_run_takes_a_scenario_file(tmp_path):
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "vestim", "run", str(EXAMPLE), "--dt", "1e-4", "--no-plots", "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("split-brake-turn: RMSE")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = 5\n")
    result = subprocess.run([sys.executable, "-m", "vestim", "run", str(bad), "--out", str(tmp_path / "bad")], capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and not (tmp_path / "bad").exists()
