"""`vestim calibrate`: the IMU's mounting and the wheel speeds' delay measured from a drive recorded on CAN."""

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from can_drives import COLUMN_MAP, MOUNTING, encode, write
from commonroad_drives import smooth_pulse
from conftest import custom_scenario, run_cli

from vestim.analysis.mounting import calibrate_mounting
from vestim.io.columns import load_column_map
from vestim.physics.params import ImuMounting, load_vehicle_file
from vestim.layout import LOG_REQUIRED
from vestim.physics.params import default_vehicle_text
from vestim.pipeline.sources import load_log
from vestim.simulation.loop import run_scenario


@pytest.fixture(scope="module")
def drive():
    """20 s of vestim's own plant (the default car) as a calibration drive goes: steady, accelerating, braking, lane changes, |a| within 3 m/s^2."""

    def steer(t):
        return 0.02 * np.sin(2.0 * np.pi * (t - 4.0) / 3.0) * smooth_pulse(t, 4.0, 7.0, 0.01) - 0.02 * np.sin(2.0 * np.pi * (t - 13.0) / 3.0) * smooth_pulse(t, 13.0, 16.0, 0.01)

    def torque(t):
        drive, brake = 250.0 * smooth_pulse(t, 8.0, 11.0, 0.5), -250.0 * smooth_pulse(t, 17.0, 19.0, 0.5) - 200.0 * smooth_pulse(t, 2.0, 3.5, 0.5)
        return np.column_stack([brake, brake, drive + brake, drive + brake])

    columns = run_scenario(custom_scenario("calibration", 20.0, steer=steer, torque=torque, truth_initial=(15.0, 0.0, 0.0)), dt=1e-4).columns
    return pd.DataFrame({name: columns[name] for name in (*LOG_REQUIRED, "vx", "vy")})


@pytest.fixture(scope="module")
def vehicle_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("vehicle") / "car.toml"
    path.write_text(default_vehicle_text())
    return path


@pytest.fixture(scope="module")
def bus_log(drive, vehicle_path, tmp_path_factory):
    """The drive on the demo car's bus: the IMU turned (1, 3, 1 deg), CAN 40 ms late."""
    return write(encode(drive, load_vehicle_file(vehicle_path).vehicle.wheel_radius), tmp_path_factory.mktemp("bus") / "drive.blf")


def test_the_mounting_and_the_delay_are_found(bus_log, vehicle_path):
    vehicle = load_vehicle_file(vehicle_path).vehicle
    column_map = load_column_map(COLUMN_MAP)
    undelayed = replace(column_map, specs={name: replace(spec, delay=0.0) for name, spec in column_map.specs.items()})
    for columns, residual_delay in ((column_map, 0.0), (undelayed, 0.04)):
        found = calibrate_mounting(load_log(bus_log, columns, vehicle), vehicle)
        for name in ("roll", "pitch", "yaw"):
            error = math.degrees(getattr(found, name) - MOUNTING[name])
            assert abs(error) < 0.3, (name, error)
            assert abs(error) < 4.0 * math.degrees(getattr(found, f"{name}_std")) + 0.05, (name, error)  # the uncertainty says how far off it may be
        assert found.wheel_delay == pytest.approx(residual_delay, abs=0.01)


def test_the_cli_writes_the_imu_table_and_refuses_a_short_drive(bus_log, drive, vehicle_path, tmp_path, capsys):
    VEHICLE = vehicle_path
    out = tmp_path / "calibrated.toml"
    code, stdout, stderr = run_cli(capsys, "calibrate", bus_log, "--vehicle", VEHICLE, "--columns", COLUMN_MAP, "--out", out)
    assert code == 0, stderr
    assert "IMU mounting: roll" in stdout and "wheel speeds lag the IMU by" in stdout
    imu = load_vehicle_file(out).imu
    assert imu is not None and abs(math.degrees(imu.pitch) - 3.0) < 0.3
    code, _, stderr = run_cli(capsys, "calibrate", bus_log, "--vehicle", VEHICLE, "--columns", COLUMN_MAP, "--out", VEHICLE)
    assert code == 2 and len(stderr.strip().splitlines()) == 1  # never over an input
    short = write(encode(drive.iloc[:5001], load_vehicle_file(VEHICLE).vehicle.wheel_radius), tmp_path / "short.blf")
    out = tmp_path / "short.toml"
    code, _, stderr = run_cli(capsys, "calibrate", short, "--vehicle", VEHICLE, "--columns", COLUMN_MAP, "--out", out)
    assert code == 2 and "needs at least 10 s" in stderr and len(stderr.strip().splitlines()) == 1 and not out.exists()


def test_the_checks_warn_of_wheel_speeds_late_against_the_gyro(bus_log, vehicle_path):
    """The map without its delays: the wheel speeds come 40 ms late, and the checks say so (with them, nothing)."""
    import warnings

    from vestim.errors import VestimWarning
    from vestim.io.log_checks import check_consistency

    vehicle = load_vehicle_file(vehicle_path).vehicle
    column_map = load_column_map(COLUMN_MAP)
    undelayed = replace(column_map, specs={name: replace(spec, delay=0.0) for name, spec in column_map.specs.items()})
    for columns, late in ((undelayed, True), (column_map, False)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", VestimWarning)
            check_consistency(load_log(bus_log, columns, vehicle, ImuMounting(**MOUNTING)), vehicle)
        said = [str(item.message) for item in caught if "after the yaw rate" in str(item.message)]
        assert bool(said) == late, said
        if late:
            assert "delay = 0.04" in said[0] or "delay = 0.03" in said[0] or "delay = 0.05" in said[0], said
