"""Noise settings of the Kalman filters (frozen, validated)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from vestim.checks import is_number
from vestim.errors import ParameterError


@dataclass(frozen=True)
class KalmanTuning:
    """Process, measurement and initial uncertainty of the EKF and the UKF (SI units).

    ``Q = diag(process^2) dt`` per step (white-noise accelerations), ``R = diag(measurement^2)``,
    ``P0 = diag(initial^2)``.  Defaults tuned on `paper` with ESP-level noise (docs/compare.md).
    """

    process: tuple[float, float, float] = (0.05, 0.05, 0.02)  # m/s^2/sqrt(Hz), m/s^2/sqrt(Hz), rad/s^2/sqrt(Hz)
    measurement: tuple[float, float, float, float] = (0.3, 0.3, 0.01, 1.0)  # ax, ay [m/s^2], yaw rate [rad/s], wheel speed [m/s]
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


DEFAULT_TUNING = KalmanTuning()
