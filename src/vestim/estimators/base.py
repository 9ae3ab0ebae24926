"""The shape every estimator shares.

- constructed valid from a vehicle (no attribute to set afterwards);
- ``step(sample)`` for streaming, one :class:`Sample` in, one :class:`StateEstimate` out;
- a batch function for a whole log, returning an :class:`EstimateResult` with
  ``.to_pandas()`` and ``.plot()``.

Measurements reach the compiled kernels as one flat row per sample, in the layout of
the ``M_*`` constants of :mod:`vestim.layout`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vestim.errors import InputError
from vestim.estimators.friction import FRICTION_KNOWN, friction_labels
from vestim.estimators.guard import status_labels
from vestim.layout import (
    E_VX, E_VY, E_YAW_RATE, ESTIMATE_SIZE, FRICTION_COLUMNS, M_MU, M_OMEGA, M_YAW_RATE, MEASUREMENT_SIZE, OFFSET_COLUMNS, STD_COLUMNS, STD_SIZE, VX_SOURCE_COLUMN, VY_WEIGHT_COLUMN, WHEEL_COUNT,
)  # fmt: skip
from vestim.plots import plot_estimates


@dataclass(frozen=True)
class Sample:
    """One sample of the sensors (ISO 8855, SI), and the road friction per wheel."""

    t: float  # s
    ax: float  # m/s^2
    ay: float  # m/s^2
    yaw_rate: float  # rad/s
    omega_fl: float  # rad/s
    omega_fr: float  # rad/s
    omega_rl: float  # rad/s
    omega_rr: float  # rad/s
    steer: float  # rad, front road-wheel angle
    mu_fl: float = 1.0  # -
    mu_fr: float = 1.0  # -
    mu_rl: float = 1.0  # -
    mu_rr: float = 1.0  # -

    def to_row(self) -> np.ndarray:
        """The measurement row in the kernels' layout."""
        return np.array(
            [
                self.ax, self.ay, self.yaw_rate,
                self.omega_fl, self.omega_fr, self.omega_rl, self.omega_rr,
                self.steer,
                self.mu_fl, self.mu_fr, self.mu_rl, self.mu_rr,
            ],
            dtype=float,
        )


@dataclass(frozen=True)
class StateEstimate:
    """An estimate of the chassis state at time ``t``."""

    t: float  # s
    vx: float  # m/s
    vy: float  # m/s
    yaw_rate: float  # rad/s
    status: str = "ok"  # or what the estimator's guard did with this sample (vestim.estimators.guard)
    mu: tuple[float, float, float, float] | None = None  # -, the friction used per wheel fl, fr, rl, rr (NaN before a usable sample)
    friction_status: str = "known"  # "known" (told), or estimated: "adapting" or "frozen" (vestim.estimators.friction)
    offsets: tuple[float, float, float, float] | None = None  # the sensor offsets removed: ax, ay [m/s^2], yaw rate [rad/s], steer [rad] (None: not estimated)
    vx_std: float = math.nan  # m/s, one standard deviation of vx (vestim.estimators.uncertainty)
    vy_std: float = math.nan  # m/s
    yaw_rate_std: float = math.nan  # rad/s
    beta_std: float = math.nan  # rad, of the sideslip

    @property
    def sideslip(self) -> float:
        """Sideslip angle ``atan2(vy, vx)`` [rad]."""
        return math.atan2(self.vy, self.vx)


def initial_from_measurement(row: np.ndarray, wheel_radius: float) -> np.ndarray:
    """Default initial estimate from a measurement row: vx from the mean wheel speed, vy = 0, r measured."""
    return np.array([float(np.mean(row[M_OMEGA : M_OMEGA + 4])) * wheel_radius, 0.0, float(row[M_YAW_RATE])])


def batch_inputs(vehicle, times, measurements, initial):
    """Validated batch inputs: ``(times, measurements, initial state, output array)``.

    ``times`` (n,) and ``measurements`` (n, MEASUREMENT_SIZE) as contiguous floats; the initial
    state from ``initial`` or, if None, from the first sample without a NaN or inf
    (:func:`initial_from_measurement`; zeros if there is none).
    """
    times = np.ascontiguousarray(times, dtype=float)
    measurements = np.ascontiguousarray(measurements, dtype=float)
    if measurements.ndim != 2 or measurements.shape != (times.shape[0], MEASUREMENT_SIZE):
        raise ValueError(f"measurements must have shape ({times.shape[0]}, {MEASUREMENT_SIZE}), got {measurements.shape}")
    check_times(times)
    start = default_initial(measurements, vehicle.wheel_radius) if initial is None else check_initial(initial)
    return times, measurements, start, np.empty((times.shape[0], ESTIMATE_SIZE))


def check_times(times: np.ndarray) -> None:
    """A ``ValueError`` unless ``times`` is a non-empty 1-D array of finite, strictly increasing sample times."""
    if times.ndim != 1 or times.size == 0 or not np.isfinite(times).all() or (times[1:] <= times[:-1]).any():
        raise ValueError("times must be a non-empty 1-D array of finite, strictly increasing sample times")


def default_initial(measurements: np.ndarray, wheel_radius: float) -> np.ndarray:
    """The initial estimate from the first sample without a NaN or inf (:func:`initial_from_measurement`; from zeros if there is none)."""
    if measurements.shape[0] and np.isfinite(measurements[0]).all():
        first = measurements[0]  # the common case, without a pass over the whole log
    else:
        finite = np.flatnonzero(np.isfinite(measurements).all(axis=1))
        first = measurements[finite[0]] if finite.size else np.zeros(MEASUREMENT_SIZE)
    return initial_from_measurement(first, wheel_radius)


def check_initial(initial) -> np.ndarray:
    """An initial estimate ``(vx, vy, yaw_rate)`` as a new float array (the filters update their state in place), or an :class:`InputError`."""
    values = np.array(initial, dtype=float).reshape(-1)
    if values.shape != (ESTIMATE_SIZE,) or not np.all(np.isfinite(values)):
        raise InputError(f"initial state must be three finite numbers vx, vy, yaw_rate, got {initial!r}")
    return values


@dataclass(frozen=True)
class EstimateResult:
    """Estimates over a whole log (arrays of equal length)."""

    estimator: str  # name, e.g. "smo"
    t: np.ndarray  # s
    vx: np.ndarray  # m/s
    vy: np.ndarray  # m/s
    yaw_rate: np.ndarray  # rad/s
    status: object = None  # per sample: "ok" or why it is degraded (array or pandas.Categorical)
    mu: np.ndarray | None = None  # (n, 4) -, the friction used per wheel fl, fr, rl, rr
    friction: object = None  # per sample: "known", "adapting" or "frozen" (pandas.Categorical)
    offsets: np.ndarray | None = None  # (n, 4): the sensor offsets removed, ax, ay [m/s^2], yaw rate [rad/s], steer [rad] (vestim.estimators.offsets)
    vx_source: object = None  # per sample: "estimator" or "wheels", which leads vx (pandas.Categorical; vestim.estimators.safety_net; None: no safety net)
    vy_weight: np.ndarray | None = None  # (n,) -: the share of the estimator's vy the safety net keeps (None: no safety net)
    std: np.ndarray | None = None  # (n, 4): one standard deviation of vx, vy [m/s], yaw rate [rad/s], sideslip [rad] (vestim.estimators.uncertainty; None: none)

    @property
    def sideslip(self) -> np.ndarray:
        """Sideslip angle ``atan2(vy, vx)`` [rad]."""
        return np.arctan2(self.vy, self.vx)

    def to_pandas(self):
        """A DataFrame with columns ``t, vx_hat, vy_hat, yaw_rate_hat, beta_hat`` (and ``vx_std ... beta_std``, ``status``, ``vx_source``, the friction and offsets where there are)."""
        import pandas as pd

        frame = pd.DataFrame(
            {
                "t": self.t,
                "vx_hat": self.vx,
                "vy_hat": self.vy,
                "yaw_rate_hat": self.yaw_rate,
                "beta_hat": self.sideslip,
            }
        )
        if self.std is not None:
            for index, column in enumerate(STD_COLUMNS):
                frame[column] = self.std[:, index]
        if self.status is not None:
            frame["status"] = self.status
        if self.vx_source is not None:
            frame[VX_SOURCE_COLUMN] = self.vx_source
        if self.vy_weight is not None:
            frame[VY_WEIGHT_COLUMN] = self.vy_weight
        if self.mu is not None:
            for wheel, column in enumerate(FRICTION_COLUMNS[:WHEEL_COUNT]):
                frame[column] = self.mu[:, wheel]
        if self.friction is not None:
            frame[FRICTION_COLUMNS[-1]] = self.friction
        if self.offsets is not None:
            for index, column in enumerate(OFFSET_COLUMNS):
                frame[column] = self.offsets[:, index]
        return frame

    def to_arrow(self):
        """The same table as :meth:`to_pandas` as a pyarrow Table (no copy of the float columns)."""
        import pandas as pd
        import pyarrow as pa

        table = pa.table(
            {
                "t": np.ascontiguousarray(self.t),
                "vx_hat": np.ascontiguousarray(self.vx),
                "vy_hat": np.ascontiguousarray(self.vy),
                "yaw_rate_hat": np.ascontiguousarray(self.yaw_rate),
                "beta_hat": self.sideslip,
            }
        )
        labels, floats = "labels", "floats"  # a column of labels per sample; float columns, one per name (a name's entry of a 2-D array)
        columns = (
            (STD_COLUMNS, floats, self.std), ("status", labels, self.status), (VX_SOURCE_COLUMN, labels, self.vx_source), ((VY_WEIGHT_COLUMN,), floats, self.vy_weight),
            (FRICTION_COLUMNS[:WHEEL_COUNT], floats, self.mu), (FRICTION_COLUMNS[-1], labels, self.friction), (OFFSET_COLUMNS, floats, self.offsets),
        )  # fmt: skip
        for names, kind, values in columns:  # in the order of to_pandas
            if values is None:
                continue
            if kind == floats:
                values = values.reshape(values.shape[0], -1)
                for index, column in enumerate(names):
                    table = table.append_column(column, pa.array(np.ascontiguousarray(values[:, index])))
            else:
                categories = values if isinstance(values, pd.Categorical) else pd.Categorical(values)
                table = table.append_column(names, pa.DictionaryArray.from_arrays(categories.codes, pa.array(list(categories.categories), pa.string())))
        return table

    def plot(self, reference=None, path=None):
        """Figure of the estimates (against ``reference``, a DataFrame with t, vx, vy, yaw_rate, if given)."""
        return plot_estimates(self, reference=reference, path=path)


@dataclass(frozen=True)
class EstimateArrays:
    """Where an estimator writes its estimates of a log (or of a part of one: :meth:`part`)."""

    estimate: np.ndarray  # (n, ESTIMATE_SIZE): vx, vy [m/s], yaw rate [rad/s]
    own_std: np.ndarray  # (n, ESTIMATE_SIZE): the estimator's own standard deviations of them (a Kalman filter's sqrt(diag P); NaN: none)
    std: np.ndarray  # (n, STD_SIZE): the estimate's standard deviations, vx, vy [m/s], yaw rate, sideslip [rad] (vestim.estimators.uncertainty)
    flags: np.ndarray  # uint8 (n,): what the guard did (vestim.estimators.guard)
    mu: np.ndarray  # (n, 4): the friction used per wheel [-]
    friction: np.ndarray  # uint8 (n,): the friction status code (vestim.estimators.friction)

    @classmethod
    def empty(cls, count: int) -> "EstimateArrays":
        return cls(np.empty((count, ESTIMATE_SIZE)), np.full((count, ESTIMATE_SIZE), np.nan), np.full((count, STD_SIZE), np.nan), np.zeros(count, dtype=np.uint8),
                   np.empty((count, WHEEL_COUNT)), np.zeros(count, dtype=np.uint8))  # fmt: skip

    def part(self, start: int, stop: int) -> "EstimateArrays":
        """Views of samples ``start .. stop - 1``."""
        return EstimateArrays(self.estimate[start:stop], self.own_std[start:stop], self.std[start:stop], self.flags[start:stop], self.mu[start:stop], self.friction[start:stop])

    def told(self, rows: np.ndarray) -> None:
        """The friction was told: the rows' friction entries, status ``known``."""
        self.mu[:] = rows[:, M_MU : M_MU + WHEEL_COUNT]
        self.friction[:] = FRICTION_KNOWN

    def result(self, name: str, times: np.ndarray) -> "EstimateResult":
        """The :class:`EstimateResult` of these arrays."""
        estimate = self.estimate
        return EstimateResult(
            estimator=name, t=times, vx=estimate[:, E_VX], vy=estimate[:, E_VY], yaw_rate=estimate[:, E_YAW_RATE], status=status_labels(self.flags),
            mu=self.mu, friction=friction_labels(self.friction), std=self.std,
        )  # fmt: skip


__all__ = [
    "EstimateArrays",
    "EstimateResult",
    "Sample",
    "StateEstimate",
    "batch_inputs",
    "check_times",
    "default_initial",
    "check_initial",
    "initial_from_measurement",
]
