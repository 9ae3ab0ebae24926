"""Sensor noise levels: measured from a log's own signals, robust to the manoeuvres, validated at the boundary."""

import numpy as np
import pytest

from vestim.errors import ParameterError
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE, MEASURED_FLOOR, SensorNoise, measure_sensor_noise, noisier_than_assumed, white_noise_level


def _drive(count=20_000, dt=0.01, seed=3):
    """Smooth manoeuvres (sines, a step through a 0.2 s ramp) with known white noise added."""
    rng = np.random.default_rng(seed)
    t = np.arange(count) * dt
    smooth = {
        "ax": 2.0 * np.sin(0.3 * t) + np.clip((t - 50.0) / 0.2, 0.0, 1.0) * 3.0,
        "ay": 6.0 * np.sin(0.8 * t),
        "yaw_rate": 0.4 * np.sin(0.8 * t),
        "steer": 0.05 * np.sin(0.8 * t),
        **{f"omega_{w}": 60.0 + 5.0 * np.sin(0.1 * t) for w in ("fl", "fr", "rl", "rr")},
    }
    sigma = {"ax": 0.4, "ay": 0.9, "yaw_rate": 0.004, "steer": 0.001, **{f"omega_{w}": 0.2 for w in ("fl", "fr", "rl", "rr")}}
    noisy = {name: values + sigma[name] * rng.standard_normal(count) for name, values in smooth.items()}
    return noisy, sigma


def test_recovers_the_white_noise_on_a_manoeuvring_signal():
    columns, sigma = _drive()
    measured = measure_sensor_noise(columns)
    assert measured.ax == pytest.approx(sigma["ax"], rel=0.05)
    assert measured.ay == pytest.approx(sigma["ay"], rel=0.05)
    assert measured.yaw_rate == pytest.approx(sigma["yaw_rate"], rel=0.05)
    assert measured.steer == pytest.approx(sigma["steer"], rel=0.05)
    assert measured.wheel_speed == pytest.approx(sigma["omega_fl"], rel=0.05)


def test_outliers_and_gaps_do_not_move_it():
    columns, sigma = _drive()
    spiky = columns["ay"].copy()
    spiky[::500] += 50.0  # a spike every 5 s
    spiky[1000:1100] = np.nan
    assert white_noise_level(spiky) == pytest.approx(sigma["ay"], rel=0.06)


def test_a_missing_or_short_channel_keeps_the_esp_level_and_a_clean_one_the_floor():
    columns, _ = _drive()
    del columns["steer"]
    columns["yaw_rate"] = columns["yaw_rate"][:50]
    columns["ax"] = np.linspace(0.0, 1.0, columns["ax"].size)  # noise-free: a straight line
    measured = measure_sensor_noise(columns)
    assert measured.steer == ESP_SENSOR_NOISE.steer and measured.yaw_rate == ESP_SENSOR_NOISE.yaw_rate
    assert measured.ax == pytest.approx(MEASURED_FLOOR * ESP_SENSOR_NOISE.ax)


@pytest.mark.parametrize("field, value", [("ay", 0.0), ("ay", -0.1), ("yaw_rate", 1.0), ("steer", float("nan")), ("ax", True)])
def test_non_physical_levels_are_refused_naming_the_key(field, value):
    with pytest.raises(ParameterError, match=f"sensors.{field}"):
        SensorNoise(**{field: value})


def test_a_log_much_noisier_than_assumed_is_named_in_one_line():
    columns, _ = _drive()  # ax 0.4, ay 0.9 m/s^2, yaw rate 0.004 rad/s
    message = noisier_than_assumed(columns, ESP_SENSOR_NOISE, "drive.csv")
    assert message.startswith("drive.csv: the sensors are noisier") and "\n" not in message
    assert "ax 0.4" in message and "ay 0.9" in message and "yaw_rate" not in message  # 4x and 9x ESP; the gyro is not
    assert noisier_than_assumed(columns, SensorNoise(ax=0.4, ay=0.9), "drive.csv") is None  # told: nothing to say
