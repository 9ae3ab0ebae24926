"""Cross-validation on a model nobody here wrote: CommonRoad's multi-body vehicle model.

29 states, suspension and roll, PAC2002 combined-slip tyres; vestim's observer knows only its
mass, geometry and tyre coefficients, pure and combined slip without camber or shifts
(examples/vehicles/commonroad_vehicle2.toml).
The logs (ideal sensors, 1 kHz) go through `vestim estimate` as a user's logs would.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("vehiclemodels", reason="commonroad-vehicle-models is a test dependency (pip install '.[test]')")

import commonroad_drives  # noqa: E402

VEHICLE = Path(__file__).resolve().parents[1] / "examples" / "vehicles" / "commonroad_vehicle2.toml"


@pytest.fixture(scope="module", params=list(commonroad_drives.DRIVES))
def drive(request, tmp_path_factory):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the model divides by zero in its own clamps
        frame = commonroad_drives.DRIVES[request.param]()
    folder = tmp_path_factory.mktemp(request.param)
    log = folder / "drive.csv"
    frame.to_csv(log, index=False)
    result = subprocess.run(
        [sys.executable, "-m", "vestim", "estimate", str(log), "--vehicle", str(VEHICLE), "--metrics", str(folder / "metrics.json"), "--friction", "known"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return request.param, frame, pd.read_csv(folder / "drive_estimate.csv"), json.loads((folder / "metrics.json").read_text())


def test_the_drive_is_a_real_manoeuvre(drive):
    name, frame, _, _ = drive
    assert np.abs(frame["ay"]).max() > 3.5
    assert np.abs(frame["vy"]).max() > 0.1
    assert frame["vx"].min() > 10.0
    assert np.all(np.isfinite(frame.to_numpy()))


def test_lateral_velocity_within_bounds(drive):
    name, frame, estimate, metrics = drive
    error = estimate["vy_hat"] - frame["vy"]
    rmse = float(np.sqrt(np.mean(error**2)))
    zero_vy = float(np.sqrt(np.mean(frame["vy"] ** 2)))
    assert rmse <= 0.10, (name, rmse)
    assert rmse <= 0.6 * zero_vy, (name, rmse, zero_vy)
    assert rmse == pytest.approx(metrics["rmse"]["vy"], rel=1e-9)


def test_longitudinal_velocity_within_bounds(drive):
    name, frame, estimate, _ = drive
    rmse = float(np.sqrt(np.mean((estimate["vx_hat"] - frame["vx"]) ** 2)))
    assert rmse <= 0.25, (name, rmse)


def test_the_friction_estimate_finds_the_grip_of_tyres_that_are_not_vestims(drive):
    """The friction estimated (``--friction estimate``) on vehicle 2, whose tyres are not vestim's.

    Told 1.1 times the file's friction, every estimator meets vy <= 0.04 on these drives
    (docs/friction.md); the estimate finds about that where the yaw moment excites it and the
    car neither brakes nor drives hard, and meets the target.  The weave's (driving at 1.2-1.5
    m/s^2 throughout, below the driving gate) needs the file's combined slip: with pure-slip
    tyres its yaw moment swings with each turn and the estimate with it (0.042 m/s).  On the
    other CommonRoad cars it does harm (benchmarks/generalization.py): it is not the default.
    """
    from vestim.io.logs import Log
    from vestim.physics.params import load_vehicle_file
    from vestim.pipeline.log_estimate import estimate

    name, frame, known, _ = drive
    vehicle_file = load_vehicle_file(VEHICLE)
    estimated = estimate(Log.from_pandas(frame.drop(columns=[c for c in frame.columns if c.startswith("mu_")])), vehicle_file.vehicle, vehicle_file.gains, friction="estimate")
    assert estimated.friction == "estimate"
    late = frame["t"].to_numpy() >= 2.0
    rmse_known = float(np.sqrt(np.mean((known["vy_hat"] - frame["vy"])[late] ** 2)))
    rmse = float(np.sqrt(np.mean((estimated.result.vy - frame["vy"].to_numpy())[late] ** 2)))
    scale = estimated.result.mu.max(axis=1)[late] / vehicle_file.vehicle.nominal_mu
    assert 1.03 < np.mean(scale) < 1.15, (name, np.mean(scale))
    assert rmse <= 0.04 and rmse < 0.7 * rmse_known, (name, rmse, rmse_known)


def test_the_shipped_vehicle_2_file_is_the_conversion_of_commonroads_parameters():
    """examples/vehicles/commonroad_vehicle2.toml is commonroad_drives.vehicle_table of vehicle 2, so the other cars convert alike."""
    import dataclasses

    from vestim.physics.params import load_vehicle_file, vehicle_from_dict

    shipped = dataclasses.asdict(load_vehicle_file(VEHICLE).vehicle)
    converted = dataclasses.asdict(vehicle_from_dict(commonroad_drives.vehicle_table(commonroad_drives.car_parameters(2)), "vehicle 2").vehicle)

    def leaves(tree, prefix=""):
        for key, value in tree.items():
            if isinstance(value, dict):
                yield from leaves(value, f"{prefix}{key}.")
            else:
                yield f"{prefix}{key}", value

    shipped, converted = dict(leaves(shipped)), dict(leaves(converted))
    assert shipped.keys() == converted.keys()
    for key, value in shipped.items():
        assert converted[key] == pytest.approx(value, rel=1e-7, abs=1e-12), key  # the file rounds B to 8 digits
