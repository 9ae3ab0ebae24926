"""The streaming shape of the Kalman filters: one sample in, the filtered estimate out."""

from __future__ import annotations

import numpy as np

from vestim.estimators.base import Sample, StateEstimate, check_initial, initial_from_measurement
from vestim.model import UNIT_SIZE, kernel_parameters
from vestim.params import Vehicle


class KalmanStreaming:
    """Shared ``step()`` of the EKF and UKF classes; subclasses give ``_cycle``."""

    def __init__(self, vehicle: Vehicle, tuning, initial=None):
        if not isinstance(vehicle, Vehicle):
            raise TypeError("vehicle must be a vestim.Vehicle")
        self.vehicle = vehicle
        self.tuning = tuning
        self._params = kernel_parameters(vehicle)
        self._Q_density = tuning.process_density()
        self._R = tuning.measurement_covariance()
        self._P = tuning.initial_covariance()
        self._unit = np.empty((4, UNIT_SIZE))
        self._initial = None if initial is None else check_initial(initial)
        self._x = None
        self._previous = None
        self._time = float("nan")

    @property
    def covariance(self) -> np.ndarray:
        """The current state covariance (a copy)."""
        return self._P.copy()

    def step(self, sample: Sample) -> StateEstimate:
        """Predict from the previous sample (its inputs held), update with ``sample``."""
        row = sample.to_row()
        if self._x is None:
            self._x = initial_from_measurement(row, self.vehicle.wheel_radius) if self._initial is None else self._initial.copy()
            dt, previous = 0.0, row
        else:
            dt = sample.t - self._time
            if not dt > 0.0:
                raise ValueError(f"sample time {sample.t} s is not after the previous one ({self._time} s)")
            previous = self._previous
        self._x = self._cycle(previous, row, dt)
        self._previous = row
        self._time = sample.t
        return StateEstimate(t=sample.t, vx=float(self._x[0]), vy=float(self._x[1]), yaw_rate=float(self._x[2]))

    def _cycle(self, previous, current, dt):  # pragma: no cover - abstract
        raise NotImplementedError
