"""The eight column-map mistakes of a real car's log on a gentle drive (|ay| < 1 m/s^2): every one refused or warned, by name; none silent."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from commonroad_drives import smooth_pulse
from conftest import custom_scenario

from vestim.errors import InputError, VestimWarning
from vestim.io.columns import load_column_map
from vestim.io.log_checks import check_consistency, check_kinematics, CheckSample
from vestim.layout import LOG_REQUIRED
from vestim.physics.params import default_vehicle
from vestim.pipeline.sources import load_log
from vestim.simulation.loop import run_scenario

RATIO = 15.8


@pytest.fixture(scope="module")
def gentle():
    """25 s at 12-15 m/s: two slow lane changes and a slow weave (|ay| < 1 m/s^2), gentle accelerating and braking (|ax| < 0.8 m/s^2)."""

    def steer(t):
        lane = 0.012 * np.sin(2.0 * np.pi * (t - 3.0) / 4.0) * smooth_pulse(t, 3.0, 7.0, 0.01) - 0.012 * np.sin(2.0 * np.pi * (t - 12.0) / 4.0) * smooth_pulse(t, 12.0, 16.0, 0.01)
        return lane + 0.008 * np.sin(2.0 * np.pi * (t - 18.0) / 3.0) * smooth_pulse(t, 18.0, 24.0, 0.01)

    def torque(t):
        drive, brake = 120.0 * smooth_pulse(t, 8.0, 11.0, 1.0), -90.0 * smooth_pulse(t, 19.0, 23.0, 1.0)
        return np.column_stack([brake, brake, drive + brake, drive + brake])

    columns = run_scenario(custom_scenario("gentle", 25.0, steer=steer, torque=torque, truth_initial=(13.0, 0.0, 0.0)), dt=1e-4).columns
    frame = pd.DataFrame({name: columns[name] for name in LOG_REQUIRED}).iloc[::10].reset_index(drop=True)  # 100 Hz
    assert frame["ay"].abs().max() < 1.0 and frame["ax"].abs().max() < 0.8
    return frame


def bus_layout(frame, radius):
    """The drive as a car's ESP log has it: SAE signs (y to the right), ay in g, yaw rate in deg/s, the steering wheel in deg, wheel speeds in m/s."""
    return pd.DataFrame({
        "t": frame["t"], "ax": frame["ax"], "ay": -frame["ay"] / 9.80665, "yaw_deg": -np.rad2deg(frame["yaw_rate"]), "yaw_rad": -frame["yaw_rate"],
        "wheel_angle": -np.rad2deg(frame["steer"]) * RATIO, **{f"v_{w}": frame[f"omega_{w}"] * radius for w in ("fl", "fr", "rl", "rr")},
    })  # fmt: skip


RIGHT = {
    "ax": 'name = "ax"', "ay": 'name = "ay"\nunit = "g"\nsign = -1', "yaw_rate": 'name = "yaw_deg"\nunit = "deg/s"\nsign = -1',
    "steer": f'name = "wheel_angle"\nunit = "deg"\nsign = -1\nsteering_ratio = {RATIO}',
    **{f"omega_{w}": f'name = "v_{w}"\nunit = "m/s"' for w in ("fl", "fr", "rl", "rr")},
}  # fmt: skip
WHEELS = tuple(f"omega_{w}" for w in ("fl", "fr", "rl", "rr"))
#: Each mistake: the tables it changes, and what the check must name.
MISTAKES = {
    "ay sign": ({"ay": 'name = "ay"\nunit = "g"'}, "'ay'"),
    "yaw-rate sign": ({"yaw_rate": 'name = "yaw_deg"\nunit = "deg/s"'}, "'yaw_rate'"),
    "steer sign": ({"steer": f'name = "wheel_angle"\nunit = "deg"\nsteering_ratio = {RATIO}'}, "'steer'"),
    "ax sign": ({"ax": 'name = "ax"\nsign = -1'}, "'ax'"),
    "no steering ratio": ({"steer": 'name = "wheel_angle"\nunit = "deg"\nsign = -1'}, "steering-wheel angle"),
    "gyro in rad/s declared deg/s": ({"yaw_rate": 'name = "yaw_rad"\nunit = "deg/s"\nsign = -1'}, "'yaw_rate'"),
    "wheel speeds without a unit": ({wheel: f'name = "v_{wheel[-2:]}"' for wheel in WHEELS}, "without a unit"),
    "wheel speeds in m/s declared km/h": ({wheel: f'name = "v_{wheel[-2:]}"\nunit = "km/h"' for wheel in WHEELS}, "declared as km/h"),
}


def _map(tmp_path, tables):
    path = tmp_path / "map.toml"
    path.write_text("".join(f"[columns.{signal}]\n{text}\n" for signal, text in {**RIGHT, **tables}.items()) + '[columns.t]\nname = "t"\n')
    return load_column_map(path)


def _checked(log_path, column_map, vehicle):
    """What the checks said: ('refused' | 'warned' | 'silent', the messages)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", VestimWarning)
        try:
            check_consistency(load_log(log_path, column_map, vehicle), vehicle)
        except InputError as error:
            return "refused", [str(error)]
    messages = [str(item.message) for item in caught if issubclass(item.category, VestimWarning)]
    return ("warned" if messages else "silent"), messages


def test_the_right_map_passes_silently_and_every_mistake_is_named(gentle, tmp_path):
    vehicle = default_vehicle()
    path = tmp_path / "gentle.csv"
    bus_layout(gentle, vehicle.wheel_radius).to_csv(path, index=False)
    outcome, messages = _checked(path, _map(tmp_path, {}), vehicle)
    assert outcome == "silent", messages
    for mistake, (tables, named) in MISTAKES.items():
        outcome, messages = _checked(path, _map(tmp_path, tables), vehicle)
        assert outcome != "silent", mistake
        assert any(named in message for message in messages), (mistake, messages)


def test_a_check_that_cannot_conclude_says_why(gentle, vehicle):
    straight = gentle.assign(steer=0.0, yaw_rate=0.0, ay=0.0, omega_rr=gentle["omega_rl"], omega_fr=gentle["omega_fl"])
    sample = CheckSample(source="straight.csv")
    sample.add({name: straight[name].to_numpy() for name in straight.columns})
    skipped = check_kinematics(sample.finish(), vehicle)
    assert len(skipped) == 3 and all("could not conclude" in line and "barely" in line for line in skipped), skipped
    standing = {name: straight[name].to_numpy()[:200] * (0.0 if name.startswith("omega") else 1.0) for name in straight.columns}
    sample = CheckSample(source="standing.csv")
    sample.add(standing)
    assert all("could not run" in line for line in check_kinematics(sample.finish(), vehicle))
    assert math.isfinite(vehicle.track_rear)
