import tomllib

import pytest

from vestim.errors import ParameterError
from vestim.physics.params import (
    DEFAULT_GAINS,
    ObserverGains,
    default_vehicle_file,
    default_vehicle_text,
    load_vehicle_file,
    vehicle_from_dict,
)
from vestim.physics.tyre import TyreCurve

BASE = """
[vehicle]
mass = 1500.0
yaw_inertia = 2500.0
lf = 1.1
lr = 1.6
track_front = 1.5
track_rear = 1.5
cg_height = 0.55
wheel_radius = 0.31
wheel_inertia = 1.2
"""


def parse(text):
    return vehicle_from_dict(tomllib.loads(text), source="car.toml")


def test_default_vehicle_file_is_valid_and_complete():
    parsed = default_vehicle_file()
    assert parsed.vehicle.mass == 1500.0
    assert parsed.gains == DEFAULT_GAINS
    again = vehicle_from_dict(tomllib.loads(default_vehicle_text()))
    assert again.vehicle == parsed.vehicle


def test_three_number_tyre_is_used_in_both_directions_and_axles():
    parsed = parse(BASE + "[tyre]\nmu = 1.0\nmu_slide = 0.8\nslip_peak = 0.17\n")
    expected = TyreCurve.from_peak(1.0, 0.8, 0.17)
    for axle in (parsed.vehicle.tyre_front, parsed.vehicle.tyre_rear):
        assert axle.longitudinal == expected and axle.lateral == expected
    assert parsed.gains is None
    assert parsed.vehicle.nominal_mu == 1.0


def test_override_precedence():
    text = BASE + (
        "[tyre]\nmu = 1.0\nmu_slide = 0.8\nslip_peak = 0.17\n"
        "[tyre.lateral]\nB = 10.0\nC = 1.3\nD = 0.95\nE = -0.5\n"
        "[tyre.front]\nmu = 0.9\nmu_slide = 0.7\nslip_peak = 0.12\n"
        "[tyre.rear.lateral]\nB = 12.0\nC = 1.4\nD = 0.9\nE = 0.1\n"
    )
    vehicle = parse(text).vehicle
    assert vehicle.tyre_front.longitudinal == TyreCurve.from_peak(0.9, 0.7, 0.12)
    assert vehicle.tyre_front.lateral == TyreCurve(B=10.0, C=1.3, D=0.95, E=-0.5)  # [tyre.lateral] beats [tyre.front]
    assert vehicle.tyre_rear.longitudinal == TyreCurve.from_peak(1.0, 0.8, 0.17)
    assert vehicle.tyre_rear.lateral == TyreCurve(B=12.0, C=1.4, D=0.9, E=0.1)


def test_axle_curve_is_its_lateral_without_a_lateral_table():
    text = BASE + "[tyre]\nmu = 1.0\nmu_slide = 0.8\nslip_peak = 0.17\n[tyre.rear]\nB = 9.0\nC = 1.5\nD = 1.0\nE = 0.0\n"
    vehicle = parse(text).vehicle
    assert vehicle.tyre_rear.lateral == TyreCurve(B=9.0, C=1.5, D=1.0, E=0.0)


def test_observer_gains_partial_table_fills_defaults():
    parsed = parse(BASE + "[tyre]\nmu = 1.0\nmu_slide = 0.8\nslip_peak = 0.17\n[observer]\nk_vx = 3\n")
    assert parsed.gains == DEFAULT_GAINS.replace(k_vx=3.0)


TYRE = "[tyre]\nmu = 1.0\nmu_slide = 0.8\nslip_peak = 0.17\n"


@pytest.mark.parametrize(
    "text, message",
    [
        (BASE.replace("mass = 1500.0\n", "") + TYRE, "missing key 'vehicle.mass'"),
        (BASE + "colour = 'red'\n" + TYRE, "unknown key 'vehicle.colour'"),
        (BASE.replace("mass = 1500.0", "mass = -3.0") + TYRE, "vehicle.mass must be > 0"),
        (BASE.replace("mass = 1500.0", "mass = 'heavy'") + TYRE, "'vehicle.mass' must be a number"),
        (BASE.replace("cg_height = 0.55", "cg_height = 5.0") + TYRE, "cg_height"),
        (BASE, "missing table [tyre]"),
        (BASE + "[tyre]\nmu = 1.0\nmu_slide = 1.2\nslip_peak = 0.17\n", "mu_slide"),
        (BASE + "[tyre]\nmu = 1.0\nmu_slide = 0.8\n", "missing key 'tyre.slip_peak'"),
        (BASE + "[tyre]\nB = 10.0\nC = 1.3\nD = 1.0\nE = 1.5\n", "E must be <= 1"),
        (BASE + "[tyre]\nmu = 1.0\nmu_slide = 0.8\nslip_peak = 0.17\nB = 3.0\n", "either"),
        (BASE + TYRE + "grip = 2\n", "unknown key 'tyre.grip'"),
        (BASE + TYRE + "[tyre.middle]\nmu = 1.0\n", "unknown table 'tyre.middle'"),
        (BASE + TYRE + "[tyre.front.lateral]\nB = 1.0\nC = 1.0\nD = 1.0\n", "missing key 'tyre.front.lateral.E'"),
        (BASE + TYRE + "[observer]\nk_vx = -1.0\n", "observer.k_vx must be > 0"),
        (BASE + TYRE + "[observer]\ngain = 1.0\n", "unknown key 'observer.gain'"),
        (BASE + TYRE + "[extra]\n", "unknown table or key 'extra'"),
        (BASE + TYRE + "[imu]\nx = 0.5\nz = 0.3\n", "unknown key 'imu.z'"),
        (BASE + TYRE + "[imu]\nx = 'front'\n", "'imu.x' must be a number"),
        (BASE + TYRE + "[imu]\ny = 12.0\n", "imu.y must be a number of metres within +-5"),
        (BASE + TYRE + "[imu]\nx = nan\n", "imu.x must be a number of metres"),
        ("imu = 3\n" + BASE + TYRE, "'imu' must be a table"),
    ],
)
def test_bad_vehicle_files_name_the_key(text, message):
    with pytest.raises(ParameterError) as caught:
        parse(text)
    assert message in str(caught.value)
    assert str(caught.value).startswith("car.toml:")
    assert "\n" not in str(caught.value)


def test_unreadable_files(tmp_path):
    with pytest.raises(ParameterError, match="not found"):
        load_vehicle_file(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[vehicle\nmass = 1")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_vehicle_file(broken)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ParameterError, match="UTF-8"):
        load_vehicle_file(binary)
    with pytest.raises(ParameterError, match="directory"):
        load_vehicle_file(tmp_path)


def test_gains_are_validated():
    with pytest.raises(ParameterError, match="eta_yaw"):
        ObserverGains(k_vx=1, k_vy=1, k_r=1, eta_force=1, eta_yaw=0)


def test_the_imu_table_is_the_accelerometers_position():
    from vestim.analysis.identify import vehicle_to_toml

    parsed = parse(BASE + TYRE + "[imu]\nx = 0.8\ny = -0.25\n")
    assert (parsed.imu.x, parsed.imu.y) == (0.8, -0.25)
    assert parse(BASE + TYRE).imu is None and parse(BASE + TYRE + "[imu]\ny = 0.1\n").imu.x == 0.0
    again = parse(vehicle_to_toml(parsed.vehicle, parsed.gains, imu=parsed.imu))  # written back, read back
    assert again.imu == parsed.imu and again.vehicle == parsed.vehicle


def test_the_friction_table_sets_the_online_friction_estimate():
    from vestim.analysis.identify import vehicle_to_toml
    from vestim.physics.adaptation import DEFAULT_FRICTION

    parsed = parse(BASE + TYRE + "[friction]\nlower = 0.2\nforgetting_time = 0.5\n")
    assert parsed.friction == DEFAULT_FRICTION.replace(lower=0.2, forgetting_time=0.5)
    assert parse(BASE + TYRE).friction is None
    again = parse(vehicle_to_toml(parsed.vehicle, parsed.gains, friction=parsed.friction))  # written back, read back
    assert again.friction == parsed.friction
    for table, key in (("[friction]\nlower = -1\n", "friction.lower"), ("[friction]\nrate = 1\n", "friction.rate"), ("[friction]\nupper = 'x'\n", "friction.upper")):
        with pytest.raises(ParameterError, match=key):
            parse(BASE + TYRE + table)
