"""Noise settings of the Kalman filters (frozen, validated; the vehicle file's ``[filter]`` table)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vestim.checks import is_number
from vestim.errors import ParameterError
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE

#: The ``[filter]`` table's keys: key -> (field, index in the field's tuple), in the order a file lists them.
FILTER_KEYS = {
    "process_vx": ("process", 0),  # m/s^2/sqrt(Hz)
    "process_vy": ("process", 1),  # m/s^2/sqrt(Hz)
    "process_yaw_rate": ("process", 2),  # rad/s^2/sqrt(Hz)
    "measurement_ax": ("measurement", 0),  # m/s^2
    "measurement_ay": ("measurement", 1),  # m/s^2
    "measurement_yaw_rate": ("measurement", 2),  # rad/s
    "measurement_wheel_speed": ("measurement", 3),  # m/s (wheel speed x radius)
    "initial_vx": ("initial", 0),  # m/s
    "initial_vy": ("initial", 1),  # m/s
    "initial_yaw_rate": ("initial", 2),  # rad/s
}
#: The ``[filter]`` table's sigma-point keys (the UKF's): alpha, beta, kappa.
SIGMA_POINT_KEYS = ("alpha", "beta", "kappa")


@dataclass(frozen=True)
class KalmanTuning:
    """Process, measurement and initial uncertainty of the EKF and the UKF (SI units).

    ``Q = diag(process^2) dt`` per step (white-noise accelerations), ``R = diag(measurement^2)``,
    ``P0 = diag(initial^2)``.  Defaults tuned on `paper` with ESP-level noise (docs/compare.md).
    """

    process: tuple[float, float, float] = (0.05, 0.05, 0.02)  # m/s^2/sqrt(Hz), m/s^2/sqrt(Hz), rad/s^2/sqrt(Hz)
    measurement: tuple[float, float, float, float] = (0.3, 0.3, 0.01, 3.0)  # ax, ay [m/s^2], yaw rate [rad/s], wheel speed [m/s]
    initial: tuple[float, float, float] = (6.0, 1.0, 0.5)  # m/s, m/s, rad/s
    alpha: float = 1.0  # UKF sigma-point spread (with kappa = 0: lambda = 0, well-conditioned weights)
    beta: float = 2.0  # UKF prior knowledge (2: Gaussian)
    kappa: float = 0.0  # UKF secondary scaling

    def __post_init__(self):
        for name, size in (("process", 3), ("measurement", 4), ("initial", 3)):
            values = tuple(getattr(self, name))
            if len(values) != size or not all(is_number(v) and v > 0 for v in values):
                raise ParameterError(f"kalman.{name} must be {size} positive numbers, got {values!r}")
            object.__setattr__(self, name, tuple(float(v) for v in values))
        if not (is_number(self.alpha) and 0 < self.alpha <= 1 and is_number(self.beta) and is_number(self.kappa) and self.kappa >= 0):
            raise ParameterError(f"kalman sigma-point parameters out of range: alpha={self.alpha}, beta={self.beta}, kappa={self.kappa}")

    def replace(self, **changes) -> "KalmanTuning":
        return replace(self, **changes)

    def process_density(self) -> np.ndarray:
        return np.diag(np.square(self.process))

    def measurement_covariance(self) -> np.ndarray:
        return np.diag(np.square(self.measurement))

    def initial_covariance(self) -> np.ndarray:
        return np.diag(np.square(self.initial))

    def to_table(self) -> dict:
        """The ``[filter]`` table that :meth:`from_table` reads back to this tuning (named keys, SI)."""
        table = {key: getattr(self, name)[index] for key, (name, index) in FILTER_KEYS.items()}
        return table | {key: float(getattr(self, key)) for key in SIGMA_POINT_KEYS}

    @classmethod
    def from_table(cls, table: dict, base: "KalmanTuning | None" = None) -> "KalmanTuning":
        """``base`` (default :data:`DEFAULT_TUNING`) with the entries of a ``[filter]`` table (keys of :data:`FILTER_KEYS`, :data:`SIGMA_POINT_KEYS`)."""
        base = DEFAULT_TUNING if base is None else base
        lists = {name: list(getattr(base, name)) for name in ("process", "measurement", "initial")}
        for key, (name, index) in FILTER_KEYS.items():
            if key in table:
                value = table[key]
                if not (is_number(value) and value > 0):
                    raise ParameterError(f"filter.{key} must be a finite number > 0, got {value!r}")
                lists[name][index] = float(value)
        points = {key: table[key] for key in SIGMA_POINT_KEYS if key in table}
        return base.replace(**{name: tuple(values) for name, values in lists.items()}, **points)

    def for_noise(self, noise, wheel_radius: float) -> "KalmanTuning":
        """This tuning with its measurement noise widened by the sensor noise ``noise`` (a :class:`~vestim.physics.sensor_noise.SensorNoise`).

        Each measurement standard deviation is the model error this tuning assumes beyond
        ESP-level noise, combined in quadrature with the sensor's:
        ``sqrt(measurement^2 - sigma_ESP^2 + sigma^2)``; the wheel speed in m/s
        (``sigma_wheel_speed wheel_radius``).  At ESP-level noise this is the tuning itself.
        """
        channels = ("ax", "ay", "yaw_rate", "wheel_speed")
        scale = (1.0, 1.0, 1.0, wheel_radius)
        widened = tuple(
            math.sqrt(max(value**2 - (getattr(ESP_SENSOR_NOISE, channel) * factor) ** 2, 0.0) + (getattr(noise, channel) * factor) ** 2)
            for value, channel, factor in zip(self.measurement, channels, scale)
        )  # fmt: skip
        return self.replace(measurement=widened)


DEFAULT_TUNING = KalmanTuning()
