"""The fitted rolling radius applies to wheel speeds given as circumferential speeds, as to wheel speeds in rad/s: one rule for estimate and validate."""

import numpy as np
import pandas as pd
from conftest import run_cli

from vestim.io.columns import load_column_map
from vestim.physics.params import default_vehicle_text, load_vehicle_file
from vestim.pipeline.sources import load_log

#: The ESP's radius against the tyres' true rolling radius: its circumferential speeds read 3% low.
ESP_SCALE = 0.97


def test_a_fitted_radius_scales_circumferential_wheel_speeds(paper_log, tmp_path, capsys):
    vehicle_path = tmp_path / "car.toml"
    vehicle_path.write_text(default_vehicle_text())
    radius = load_vehicle_file(vehicle_path).vehicle.wheel_radius
    frame = paper_log.iloc[::10].reset_index(drop=True)
    log = tmp_path / "drive.csv"
    frame.assign(**{f"omega_{w}": frame[f"omega_{w}"] * radius * ESP_SCALE for w in ("fl", "fr", "rl", "rr")}).drop(columns=[f"mu_{w}" for w in ("fl", "fr", "rl", "rr")]).to_csv(log, index=False)
    column_map = tmp_path / "map.toml"
    column_map.write_text("".join(f'[columns.omega_{w}]\nname = "omega_{w}"\nunit = "m/s"\n' for w in ("fl", "fr", "rl", "rr")))
    fitted = tmp_path / "fitted.toml"
    code, out, err = run_cli(capsys, "fit-tyre", log, "--vehicle", vehicle_path, "--columns", column_map, "--out", fitted)
    assert code == 0, err
    fitted_file = load_vehicle_file(fitted)
    assert fitted_file.vehicle.wheel_radius / radius - 1.0 > 0.02  # the 3% found
    assert fitted_file.wheel_speeds is not None and fitted_file.wheel_speeds.radius == radius  # the radius the speeds are read with, kept
    # the log reads the same with either file: the wheels' spin; the model's radius makes the speed
    base_read = load_log(log, load_column_map(column_map), load_vehicle_file(vehicle_path).vehicle, speed_radius=load_vehicle_file(vehicle_path).speed_radius)
    fitted_read = load_log(log, load_column_map(column_map), fitted_file.vehicle, speed_radius=fitted_file.speed_radius)
    assert np.array_equal(base_read.columns["omega_fl"], fitted_read.columns["omega_fl"])
    errors = {}
    for name, vehicle in (("base", vehicle_path), ("fitted", fitted)):
        out_path = tmp_path / f"{name}.csv"
        code, out, err = run_cli(capsys, "estimate", log, "--vehicle", vehicle, "--columns", column_map, "--out", out_path, "--checks", "off")
        assert code == 0, err
        estimate = pd.read_csv(out_path)
        late = estimate["t"] >= 2.0
        errors[name] = float(np.sqrt(np.mean((estimate["vx_hat"] - frame["vx"])[late] ** 2)))
    assert errors["fitted"] < 0.5 * errors["base"], errors  # the fitted radius is used (it made no difference before)


def test_estimate_with_the_fitted_file_is_validates_scoring_run(paper_log, tmp_path, capsys):
    """m/s wheel speeds 3% low: validate fits the radius and scores; estimate with its fitted file gives the same estimate (the net off: validate scores the estimators alone)."""
    vehicle_path = tmp_path / "car.toml"
    vehicle_path.write_text(default_vehicle_text())
    radius = load_vehicle_file(vehicle_path).vehicle.wheel_radius
    frame = paper_log.iloc[::10].reset_index(drop=True).drop(columns=[f"mu_{w}" for w in ("fl", "fr", "rl", "rr")])
    log = tmp_path / "drive.csv"
    frame.assign(**{f"omega_{w}": frame[f"omega_{w}"] * radius * ESP_SCALE for w in ("fl", "fr", "rl", "rr")}).to_csv(log, index=False)
    column_map = tmp_path / "map.toml"
    column_map.write_text("".join(f'[columns.omega_{w}]\nname = "omega_{w}"\nunit = "m/s"\n' for w in ("fl", "fr", "rl", "rr")))
    code, _, err = run_cli(capsys, "validate", log, "--vehicle", vehicle_path, "--columns", column_map, "--split", "8", "--trials", "0", "--out", tmp_path / "validation")
    assert code == 0, err
    code, _, err = run_cli(capsys, "estimate", log, "--vehicle", tmp_path / "validation" / "fitted_vehicle.toml", "--columns", column_map, "--out", tmp_path / "estimate.csv",
                           "--safety-net", "off")  # fmt: skip
    assert code == 0, err
    scored, estimated = pd.read_parquet(tmp_path / "validation" / "estimates.parquet"), pd.read_csv(tmp_path / "estimate.csv")
    for name in ("vx_hat", "vy_hat", "yaw_rate_hat"):
        assert np.allclose(estimated[name], scored[f"smo.{name}"], rtol=1e-12, atol=1e-12), name
