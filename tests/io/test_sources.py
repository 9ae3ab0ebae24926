"""Logs completed with the vehicle: synthesized free-rolling wheel speeds (vestim.pipeline.sources, vestim.physics.model)."""

import numpy as np
import pandas as pd
import pytest

from vestim.errors import InputError
from vestim.io.logs import read_log
from vestim.layout import LOG_REQUIRED, WHEELS
from vestim.physics.free_rolling import free_rolling_wheel_speed, free_rolling_wheel_speeds
from vestim.physics.model import kernel_parameters
from vestim.pipeline.sources import load_log

FREE_ROLLING_MAP = "".join(f"[columns.omega_{w}]\nsynthesize = 'free-rolling'\n" for w in WHEELS)


def _samples(count=500, seed=3):
    rng = np.random.default_rng(seed)
    vx = rng.uniform(-5.0, 40.0, count)
    yaw_rate = rng.uniform(-1.0, 1.0, count)
    steer = rng.uniform(-0.5, 0.5, count)
    steer[::17] = np.nan  # a missing steer sample: NaN on the front wheels only
    return vx, yaw_rate, steer


def test_compiled_free_rolling_kernel_equals_its_python(vehicle):
    flat = kernel_parameters(vehicle).vehicle
    vx, yaw_rate, steer = _samples()
    for wheel in range(len(WHEELS)):
        compiled = free_rolling_wheel_speeds(flat, wheel, vx, yaw_rate, steer)
        python = free_rolling_wheel_speeds.py_func(flat, wheel, vx, yaw_rate, steer)
        assert np.array_equal(compiled, python, equal_nan=True), WHEELS[wheel]


def test_free_rolling_is_the_formula_without_vy(vehicle):
    """omega_i = (vx - r y_i) cos(delta_i) / R: no vy, and no r x_i (that term goes with vy)."""
    vx, yaw_rate, steer = _samples()
    half = {"fl": vehicle.track_front / 2, "fr": -vehicle.track_front / 2, "rl": vehicle.track_rear / 2, "rr": -vehicle.track_rear / 2}
    for index, wheel in enumerate(WHEELS):
        angle = steer if index < 2 else 0.0
        expected = (vx - yaw_rate * half[wheel]) * np.cos(angle) / vehicle.wheel_radius
        assert np.allclose(free_rolling_wheel_speed(vehicle, index, vx, yaw_rate, steer), expected, rtol=1e-15, atol=0, equal_nan=True), wheel
    assert np.all(np.isfinite(free_rolling_wheel_speed(vehicle, 2, vx, yaw_rate, steer)))  # a rear wheel ignores the steer
    with pytest.raises(ValueError, match="wheel_index"):
        free_rolling_wheel_speed(vehicle, 4, vx, yaw_rate, steer)


def _log_without_wheel_speeds(tmp_path, vx=True):
    t = np.arange(200) * 0.01
    frame = pd.DataFrame({"t": t, "ax": 0.0, "ay": 0.5, "yaw_rate": 0.05, "steer": 0.02 * np.sin(t)})
    if vx:
        frame["vx"] = 20.0
    path = tmp_path / "drive.csv"
    frame.to_csv(path, index=False)
    mapping = tmp_path / "map.toml"
    mapping.write_text(FREE_ROLLING_MAP)
    from vestim.io.columns import load_column_map

    return path, load_column_map(mapping)


def test_read_log_records_the_synthesized_columns_and_load_log_fills_them(tmp_path, vehicle):
    path, columns = _log_without_wheel_speeds(tmp_path)
    raw = read_log(path, columns)
    assert raw.synthesize == tuple(f"omega_{w}" for w in WHEELS)
    assert not any(name.startswith("omega_") for name in raw.columns)
    log = load_log(path, columns, vehicle)
    assert log.synthesize == ()
    assert list(log.columns)[-4:] == [f"omega_{w}" for w in WHEELS]
    for index, wheel in enumerate(WHEELS):
        c = log.columns
        assert np.array_equal(c[f"omega_{wheel}"], free_rolling_wheel_speed(vehicle, index, c["vx"], c["yaw_rate"], c["steer"]))


def test_synthesized_wheel_speeds_need_the_vehicle_and_a_reference_vx(tmp_path, vehicle):
    path, columns = _log_without_wheel_speeds(tmp_path)
    with pytest.raises(InputError, match="synthesized wheel speeds need the vehicle") as caught:
        load_log(path, columns)
    assert str(caught.value).startswith(columns.source + ":")
    path, columns = _log_without_wheel_speeds(tmp_path, vx=False)
    with pytest.raises(InputError, match="synthesized wheel speeds need a reference 'vx' column") as caught:
        load_log(path, columns, vehicle)
    assert str(caught.value).startswith(str(path) + ":")


def test_load_log_without_synthesis_is_read_log(tmp_path, vehicle):
    t = np.arange(100) * 0.01
    frame = pd.DataFrame({name: (t if name == "t" else 0.1) for name in LOG_REQUIRED})
    path = tmp_path / "plain.parquet"
    frame.to_parquet(path)
    a, b = read_log(path), load_log(path, vehicle=vehicle)
    assert a.columns.keys() == b.columns.keys() and all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns)


def test_accelerometers_away_from_the_cg_are_moved_to_it(tmp_path):
    """The paper's drive measured 0.8 m ahead of and 0.3 m right of the CG: with [imu] the estimate is the CG log's."""
    import numpy as np
    import pandas as pd

    from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
    from vestim.physics.params import default_vehicle_text, load_vehicle_file
    from vestim.pipeline.log_estimate import estimate
    from vestim.pipeline.sources import load_log
    from vestim.simulation.loop import run_scenario
    from vestim.simulation.scenarios import SCENARIOS

    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    frame = pd.DataFrame({name: columns[name] for name in LOG_REQUIRED + LOG_OPTIONAL})
    x, y = 0.8, -0.3
    r = frame["yaw_rate"].to_numpy()
    r_dot = np.gradient(r, frame["t"].to_numpy())
    measured = frame.assign(ax=frame["ax"] - r_dot * y - r**2 * x, ay=frame["ay"] + r_dot * x - r**2 * y)  # a_p = a_cg + r_dot z x p - r^2 p
    frame.to_csv(tmp_path / "cg.csv", index=False)
    measured.to_csv(tmp_path / "imu.csv", index=False)
    (tmp_path / "car.toml").write_text(default_vehicle_text())
    (tmp_path / "imu.toml").write_text(default_vehicle_text() + f"\n[imu]\nx = {x}\ny = {y}\n")
    plain, mounted = load_vehicle_file(tmp_path / "car.toml"), load_vehicle_file(tmp_path / "imu.toml")

    def vy_rmse(log_name, vehicle_file):
        log = load_log(tmp_path / log_name, None, vehicle_file.vehicle, vehicle_file.imu)
        return estimate(log, vehicle_file.vehicle, vehicle_file.gains).metrics["rmse"]["vy"], log

    at_cg, _ = vy_rmse("cg.csv", plain)
    ignored, _ = vy_rmse("imu.csv", plain)
    moved, log = vy_rmse("imu.csv", mounted)
    assert np.abs(log.columns["ax"] - frame["ax"].to_numpy())[50:-50].max() < 0.02  # back at the CG, to the yaw acceleration's fit
    assert moved < at_cg + 2e-3 and ignored > 5 * moved
