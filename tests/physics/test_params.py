import tomllib

import pytest

from vestim.errors import ParameterError
from vestim.physics.kalman_tuning import DEFAULT_TUNING, KalmanTuning
from vestim.physics.params import (
    BOUNDARY_LAYER_SIGMAS,
    DEFAULT_GAINS,
    ObserverGains,
    default_vehicle_file,
    default_vehicle_text,
    load_vehicle_file,
    vehicle_from_dict,
)
from vestim.physics.sensor_noise import SensorNoise
from vestim.physics.tyre import TyreCurve
from vestim.physics.vehicle_writer import vehicle_file_to_toml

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


COMBINED = "[tyre.combined]\nr_bx1 = 13.276\nr_bx2 = -13.778\nr_cx1 = 1.2568\nr_ex1 = 0.65225\nr_by1 = 7.1433\nr_by2 = 9.1916\nr_cy1 = 1.0719\nr_ey1 = -0.27572\n"

OBSERVER = "[observer]\nk_vx = 3.0\nk_vy = 2.0\nk_r = 1.0\neta_force = 500.0\neta_yaw = 0.02\n"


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
        (BASE + TYRE + "[tyre.combined]\nr_bx1 = 13.0\n", "missing key 'tyre.combined.r_bx2'"),
        (BASE + TYRE + "[tyre.combined]\nr_hx1 = 0.005\n", "unknown key 'tyre.combined.r_hx1'"),
        (BASE + TYRE.replace("[tyre]\n", "[tyre]\ncombined = 3\n"), "'tyre.combined' must be a table"),
        (BASE + TYRE + COMBINED.replace("r_cx1 = 1.2568", "r_cx1 = 3.0"), "r_cx1 must be in (0, 2.5]"),
        (BASE + TYRE + COMBINED.replace("r_by1 = 7.1433", "r_by1 = 'stiff'"), "'tyre.combined.r_by1' must be a number"),
        (BASE + TYRE + COMBINED.replace("r_ey1 = -0.27572", "r_ey1 = 1.5"), "r_ey1 must be <= 1"),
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
    parsed = parse(BASE + TYRE + "[imu]\nx = 0.8\ny = -0.25\n")
    assert (parsed.imu.x, parsed.imu.y) == (0.8, -0.25)
    assert parse(BASE + TYRE).imu is None and parse(BASE + TYRE + "[imu]\ny = 0.1\n").imu.x == 0.0
    again = parse(vehicle_file_to_toml(parsed))  # written back, read back
    assert again.imu == parsed.imu and again.vehicle == parsed.vehicle


def test_the_friction_table_sets_the_online_friction_estimate():
    from vestim.physics.adaptation import DEFAULT_FRICTION

    parsed = parse(BASE + TYRE + "[friction]\nlower = 0.2\nforgetting_time = 0.5\n")
    assert parsed.friction == DEFAULT_FRICTION.replace(lower=0.2, forgetting_time=0.5)
    assert parse(BASE + TYRE).friction is None
    again = parse(vehicle_file_to_toml(parsed))  # written back, read back
    assert again.friction == parsed.friction
    for table, key in (("[friction]\nlower = -1\n", "friction.lower"), ("[friction]\nrate = 1\n", "friction.rate"), ("[friction]\nupper = 'x'\n", "friction.upper")):
        with pytest.raises(ParameterError, match=key):
            parse(BASE + TYRE + table)


def test_the_sensors_table_widens_the_smo_boundary_layers_and_the_filters_noise():
    parsed = parse(BASE + TYRE + "[sensors]\nay = 0.9\nyaw_rate = 0.02\n")
    assert parsed.sensors == SensorNoise(ay=0.9, yaw_rate=0.02)
    gains = parsed.observer_gains
    assert gains.eta_force == pytest.approx(BOUNDARY_LAYER_SIGMAS * parsed.vehicle.mass * 0.9)  # 3 m sigma_ay
    assert gains.eta_yaw == pytest.approx(BOUNDARY_LAYER_SIGMAS * 0.02)
    assert (gains.k_vx, gains.k_vy, gains.k_r) == (DEFAULT_GAINS.k_vx, DEFAULT_GAINS.k_vy, DEFAULT_GAINS.k_r)
    measurement = parsed.filter_tuning.measurement
    assert measurement[1] == pytest.approx((DEFAULT_TUNING.measurement[1] ** 2 - 0.1**2 + 0.9**2) ** 0.5)
    assert measurement[0] == pytest.approx(DEFAULT_TUNING.measurement[0])  # ax at its ESP-typical level: unchanged
    # no [sensors]: the shipped defaults exactly; an [observer] table wins over the noise rule
    plain = parse(BASE + TYRE)
    assert plain.sensors is None and plain.observer_gains == DEFAULT_GAINS and plain.filter_tuning == DEFAULT_TUNING
    assert parse(BASE + TYRE + OBSERVER + "[sensors]\nay = 0.9\n").observer_gains == parse(BASE + TYRE + OBSERVER).gains
    # a quiet sensor never narrows the layers below the shipped ones
    quiet = parse(BASE + TYRE + "[sensors]\nax = 0.001\nay = 0.001\nyaw_rate = 0.0001\n").observer_gains
    assert (quiet.eta_force, quiet.eta_yaw) == (DEFAULT_GAINS.eta_force, DEFAULT_GAINS.eta_yaw)
    assert parse(vehicle_file_to_toml(parsed)).sensors == parsed.sensors  # written back, read back
    for table, key in (("[sensors]\nay = -1\n", "sensors.ay"), ("[sensors]\nay = 50\n", "sensors.ay"), ("[sensors]\nspeed = 1\n", "sensors.speed"),
                       ("[sensors]\nsteer = 'x'\n", "sensors.steer"), ("[sensors]\nyaw_rate = nan\n", "sensors.yaw_rate")):
        with pytest.raises(ParameterError, match=key):
            parse(BASE + TYRE + table)


def test_the_prefilter_table_gives_the_cutoff_and_is_written_back():
    from vestim.physics.prefilter import Prefilter

    parsed = parse(BASE + TYRE + "[prefilter]\ncutoff = 12\n")
    assert parsed.prefilter == Prefilter(12.0) and parse(BASE + TYRE).prefilter is None
    assert parse(vehicle_file_to_toml(parsed)).prefilter == parsed.prefilter
    for table, key in (("[prefilter]\ncutoff = 0\n", "prefilter.cutoff"), ("[prefilter]\norder = 2\n", "prefilter.order"),
                       ("[prefilter]\ncutoff = 'fast'\n", "prefilter.cutoff"), ("prefilter = 10\n", "prefilter")):  # fmt: skip
        with pytest.raises(ParameterError, match=key):
            parse(BASE + TYRE + table)


def test_the_filter_table_sets_the_kalman_filters_noise_by_name():
    parsed = parse(BASE + TYRE + "[filter]\nmeasurement_ay = 0.7\nprocess_vy = 0.2\nalpha = 0.5\n")
    tuning = parsed.filter_tuning
    assert tuning.measurement == (DEFAULT_TUNING.measurement[0], 0.7, *DEFAULT_TUNING.measurement[2:])
    assert tuning.process[1] == 0.2 and tuning.alpha == 0.5
    assert parse(vehicle_file_to_toml(parsed)).filter == tuning  # written back, read back
    assert KalmanTuning.from_table(DEFAULT_TUNING.to_table()) == DEFAULT_TUNING
    for table, key in (("[filter]\nmeasurement_ay = 0\n", "filter.measurement_ay"), ("[filter]\nmeasurement = 1\n", "filter.measurement"),
                       ("[filter]\nprocess_vx = 'a'\n", "filter.process_vx")):
        with pytest.raises(ParameterError, match=key):
            parse(BASE + TYRE + table)


def test_the_combined_table_gives_the_tyres_combined_slip_and_is_written_back():
    from vestim.physics.combined_slip import CombinedSlip

    assert parse(BASE + TYRE).vehicle.combined_slip is None  # pure slip: the paper's tyres
    parsed = parse(BASE + TYRE + COMBINED + "r_vy1 = -0.03\n")
    assert parsed.vehicle.combined_slip == CombinedSlip(13.276, -13.778, 1.2568, 0.65225, 7.1433, 9.1916, 1.0719, -0.27572, r_vy1=-0.03)
    assert parsed.vehicle.combined_slip.r_vy5 == 0.0  # the induced force's other coefficients default to none
    again = parse(vehicle_file_to_toml(parsed))  # written back, read back
    assert again.vehicle == parsed.vehicle
