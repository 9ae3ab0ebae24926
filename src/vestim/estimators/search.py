"""What `vestim tune` may choose for each estimator: log-uniform ranges of its settings (:class:`SearchSpace`).

The ranges span about two decades around the shipped defaults, wide enough to reach the
settings a noisy real car needs (the SMO's boundary layers up to 30 m/s^2 of force per unit
mass: a linear observer) and narrow enough that each trial is a plausible observer.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable

from vestim.physics.kalman_tuning import FILTER_KEYS, KalmanTuning
from vestim.physics.params import ObserverGains, Vehicle


@dataclass(frozen=True)
class SearchSpace:
    """Log-uniform ranges of an estimator's settings, and how settings are built from values and read back."""

    ranges: Callable  # (vehicle) -> {name: (low, high)}, SI units
    build: Callable  # ({name: value}, base options) -> options: base with the values
    read: Callable  # (options) -> {name: value}

    def options(self, vehicle: Vehicle, suggest, base) -> object:
        """``base`` with the values ``suggest(name, low, high, log=True)`` picks in each range (optuna's ``trial.suggest_float``); what is not searched stays ``base``'s."""
        return self.build({name: suggest(name, low, high, log=True) for name, (low, high) in self.ranges(vehicle).items()}, base)

    def start(self, vehicle: Vehicle, options) -> dict:
        """``options`` as values of the ranges (clipped into them): a first trial."""
        values = self.read(options)
        return {name: min(max(values[name], low), high) for name, (low, high) in self.ranges(vehicle).items()}


def _smo_ranges(vehicle: Vehicle) -> dict:
    return {
        "k_vx": (0.5, 50.0), "k_vy": (0.3, 50.0), "k_r": (0.1, 50.0),  # m/s^2, m/s^2, rad/s^2
        "eta_force": (0.1 * vehicle.mass, 30.0 * vehicle.mass),  # N: 0.1 .. 30 m/s^2 of force per unit mass
        "eta_yaw": (1e-3, 0.3),  # rad/s
    }  # fmt: skip


def _kalman_ranges(vehicle: Vehicle) -> dict:
    return {
        "process_vx": (0.005, 5.0), "process_vy": (0.005, 5.0), "process_yaw_rate": (0.002, 2.0),
        "measurement_ax": (0.05, 5.0), "measurement_ay": (0.05, 5.0), "measurement_yaw_rate": (0.001, 0.1), "measurement_wheel_speed": (0.05, 10.0),
    }  # fmt: skip


#: The SMO's gains and boundary layers (paper eqs 42-44, 50).
SMO_SEARCH = SearchSpace(
    ranges=_smo_ranges,
    build=lambda values, base: base.replace(**values),
    read=lambda gains: {item.name: getattr(gains, item.name) for item in fields(ObserverGains)},
)
#: The Kalman filters' process and measurement noise (not the initial uncertainty, which a drive forgets).
KALMAN_SEARCH = SearchSpace(
    ranges=_kalman_ranges,
    build=lambda values, base: KalmanTuning.from_table(values, base),
    read=lambda tuning: {key: value for key, value in tuning.to_table().items() if key in FILTER_KEYS},
)
