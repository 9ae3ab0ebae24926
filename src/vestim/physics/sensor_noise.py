"""How noisy the car's sensors are (the vehicle file's ``[sensors]`` table), and how to measure it on a log.

The SMO's boundary layers and the Kalman filters' measurement noise follow from these levels
(:func:`vestim.physics.params.noise_aware_gains`, :meth:`KalmanTuning.for_noise
<vestim.physics.kalman_tuning.KalmanTuning.for_noise>`; the rule in docs/real-data.md).
Without a ``[sensors]`` table the levels are ESP-typical (:data:`ESP_SENSOR_NOISE`) and the
shipped gains apply.  ``vestim fit-tyre`` measures them on the fit part of a drive
(:func:`measure_sensor_noise`) and writes them into the fitted vehicle file.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from vestim.checks import is_number
from vestim.errors import ParameterError
from vestim.layout import WHEELS


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviation of each sensor's white noise (SI units, ISO 8855)."""

    ax: float = 0.1  # m/s^2, longitudinal accelerometer
    ay: float = 0.1  # m/s^2, lateral accelerometer
    yaw_rate: float = 0.005  # rad/s, yaw-rate gyro
    wheel_speed: float = 0.1  # rad/s, each wheel-speed sensor
    steer: float = 0.002  # rad, road-wheel angle

    def __post_init__(self):
        for item in fields(self):
            value = getattr(self, item.name)
            limit = NOISE_LIMITS[item.name]
            if not (is_number(value) and 0.0 < value <= limit):
                raise ParameterError(f"sensors.{item.name} must be a standard deviation > 0 and <= {limit:g} (SI), got {value!r}")
            object.__setattr__(self, item.name, float(value))

    def replace(self, **changes) -> "SensorNoise":
        """A copy with some levels changed (validated again)."""
        return replace(self, **changes)


#: Largest standard deviation a ``[sensors]`` entry may give (SI): beyond these the channel carries no information.
NOISE_LIMITS = {"ax": 10.0, "ay": 10.0, "yaw_rate": 0.5, "wheel_speed": 20.0, "steer": 0.2}
#: ESP-typical noise levels: the default, and those of ``--sensors esp`` in simulation.
ESP_SENSOR_NOISE = SensorNoise()
#: A normal distribution's standard deviation per median absolute deviation.
MAD_TO_SIGMA = 1.4826
#: Smallest level :func:`measure_sensor_noise` reports, as a fraction of the ESP-typical one (a noise-free simulation gives 0).
MEASURED_FLOOR = 0.01
#: Fewest finite samples a channel needs to be measured; with fewer it keeps the ESP-typical level.
MEASURE_MIN_SAMPLES = 100


def white_noise_level(values: np.ndarray) -> float:
    """Standard deviation of the white noise on a sampled signal [its unit], NaN if it has too few finite samples.

    From the second difference ``x[k+1] - 2 x[k] + x[k-1]``, which removes a signal that is
    smooth over three samples and leaves ``6 sigma^2`` of variance from white noise; its
    spread is taken as the median absolute deviation (robust to the manoeuvres' own steps and
    to outliers), so that ``sigma = 1.4826 MAD / sqrt(6)``.  Repeated samples of a decimated
    channel count as samples.
    """
    values = np.asarray(values, dtype=float)
    second = np.diff(values[np.isfinite(values)], 2)
    if second.size < MEASURE_MIN_SAMPLES:
        return float("nan")
    return float(MAD_TO_SIGMA * np.median(np.abs(second - np.median(second))) / np.sqrt(6.0))


def measure_sensor_noise(columns: dict) -> SensorNoise:
    """The sensor noise levels of a log's columns (``ax``, ``ay``, ``yaw_rate``, ``omega_*``, ``steer``): :func:`white_noise_level` per channel.

    The wheel speed is the median of the four wheels' levels; a channel the log lacks, or
    measures on too few samples, keeps the ESP-typical level; a level below
    :data:`MEASURED_FLOOR` of the ESP-typical one (a noise-free simulation) is raised to it.
    """
    measured = {}
    for item in fields(SensorNoise):
        name = item.name
        names = [f"omega_{w}" for w in WHEELS] if name == "wheel_speed" else [name]
        levels = [white_noise_level(columns[column]) for column in names if column in columns]
        level = float(np.nanmedian(levels)) if levels and np.isfinite(levels).any() else float("nan")
        typical = getattr(ESP_SENSOR_NOISE, name)
        measured[name] = typical if not np.isfinite(level) else min(max(level, MEASURED_FLOOR * typical), NOISE_LIMITS[name])
    return SensorNoise(**measured)


#: A channel whose measured noise is this many times what the estimators assume is warned about.
NOISIER_FACTOR = 3.0
#: The noise of a long log is measured on its first this many samples.
NOISE_CHECK_SAMPLES = 200_000
#: The channels whose noise sets the estimators' settings, and their units.
NOISE_SETTING_CHANNELS = {"ax": "m/s^2", "ay": "m/s^2", "yaw_rate": "rad/s"}


def noisier_than_assumed(columns: dict, assumed: SensorNoise, source: str, gain: float = 1.0) -> str | None:
    """A one-line warning if a log's accelerometers or gyro are much noisier than ``assumed`` (else None).

    Measured (:func:`white_noise_level`) on the first :data:`NOISE_CHECK_SAMPLES` samples; a
    channel :data:`NOISIER_FACTOR` times noisier than assumed is named, with the level to give.
    ``gain``: the columns are in front of a prefilter of this white-noise gain, and the
    estimators see their noise times it (second differences do not see low-passed noise, so
    the noise is measured in front of the filter).
    """
    found = []
    for channel, unit in NOISE_SETTING_CHANNELS.items():
        if channel not in columns:
            continue
        level = gain * white_noise_level(np.asarray(columns[channel])[:NOISE_CHECK_SAMPLES])
        expected = getattr(assumed, channel)
        if np.isfinite(level) and level > NOISIER_FACTOR * expected:
            behind = " behind the prefilter" if gain != 1.0 else ""
            found.append(f"{channel} {level:.3g} {unit}{behind} ({level / expected:.0f}x the {expected:.3g} assumed)")
    if not found:
        return None
    return (
        f"{source}: the sensors are noisier than the estimators assume: {', '.join(found)}; give them in the vehicle file's [sensors] "
        "(vestim fit-tyre measures them), or tune the estimators (vestim tune); going on"
    )
