"""The time series a report draws, read from one table layout shared by every job.

The layout ("wide"): a ``t`` column; the truth or reference ``vx``, ``vy``, ``yaw_rate``; the
inputs (``steer``, ``ax``, ``ay``, ``omega_*``, ``mu_*``, ``torque_*``, ``brake_*``, and any
``<channel>_measured``); and per estimator ``<name>.<field>`` with field ``vx_hat``,
``vy_hat``, ``yaw_rate_hat``, ``status``, and any further estimate (``mu_hat_fl``,
``ay_bias_hat`` ...).  `vestim compare` and `validate` write it as ``estimates.parquet``;
`run`'s ``timeseries.csv`` and an estimate with its log are put into it when read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vestim.errors import InputError, shown
from vestim.layout import ESTIMATE_FIELDS, ESTIMATOR_SEPARATOR, FRICTION_COLUMNS, STD_COLUMNS, VX_SOURCE_COLUMN, WHEELS, estimate_column

#: The input groups a report draws, in order: title -> column-name prefixes.
INPUT_GROUPS = {
    "steering angle [rad]": ("steer",),
    "accelerations [m/s^2]": ("ax", "ay"),
    "measured yaw rate [rad/s]": ("yaw_rate_measured",),
    "wheel speeds [rad/s]": ("omega_",),
    "drive torques [N m]": ("torque_",),
    "brake torques [N m]": ("brake_",),
    "friction coefficient [-]": ("mu_",),
}
#: Estimates beyond the three states, by what they are: title -> column-name patterns.
EXTRA_GROUPS = {
    "friction estimates [-]": tuple(f"mu_hat_{wheel}" for wheel in WHEELS),
    "sensor offset estimates": ("ax_bias_hat", "ay_bias_hat", "yaw_rate_bias_hat", "steer_offset_hat"),
}


@dataclass(frozen=True)
class EstimatorSeries:
    """One estimator's series: its states (a subset of vx, vy, yaw_rate), its status and further estimates."""

    states: dict  # "vx" | "vy" | "yaw_rate" -> array
    status: np.ndarray | None = None  # labels per sample
    extras: dict = field(default_factory=dict)  # column name -> array (mu_hat_fl, ay_bias_hat ...)
    std: dict = field(default_factory=dict)  # "vx" | "vy" | "yaw_rate" | "sideslip" -> one standard deviation per sample (the *_std columns)

    @property
    def sideslip(self) -> np.ndarray | None:
        """atan2(vy, vx) [rad], where both are estimated."""
        if "vx" in self.states and "vy" in self.states:
            return np.arctan2(self.states["vy"], self.states["vx"])
        return None


@dataclass(frozen=True)
class Series:
    """What the time-series figures of a report show."""

    t: np.ndarray  # s
    truth: dict  # "vx" | "vy" | "yaw_rate" -> array (any subset)
    estimators: dict  # name -> EstimatorSeries, in the table's order
    inputs: dict  # group title -> {column name -> array}
    truth_label: str = "truth"  # "truth" (simulation) or "reference" (a log)
    markers: tuple = ()  # (t [s], label): vertical lines, e.g. validate's split

    @property
    def truth_sideslip(self) -> np.ndarray | None:
        if "vx" in self.truth and "vy" in self.truth:
            return np.arctan2(self.truth["vy"], self.truth["vx"])
        return None


#: The friction status column of an estimator (a label per sample, not a series to draw).
FRICTION_STATUS = FRICTION_COLUMNS[-1]
#: An estimator's columns of labels per sample (not series to draw): the friction status and the safety net's vx source.
LABEL_COLUMNS = (FRICTION_STATUS, VX_SOURCE_COLUMN)


def _numeric(frame, column: str, source: str) -> np.ndarray:
    """The column as floats; text, lists or tables in it are a damaged output (one line naming ``source`` and the column)."""
    try:
        values = np.asarray(frame[column], dtype=float)
    except (TypeError, ValueError):
        values = None
    if values is None or values.ndim != 1:
        raise InputError(f"{source}: damaged output (column '{shown(column)}' must hold numbers)")
    return values


def _labels(frame, column: str, source: str) -> np.ndarray:
    """A status column's labels; values that cannot be labels (lists, tables) are a damaged output."""
    import pandas as pd

    labels = np.asarray(frame[column], dtype=object)
    try:
        pd.unique(labels)
    except TypeError:  # unhashable values
        labels = None
    if labels is None or labels.ndim != 1:
        raise InputError(f"{source}: damaged output (column '{shown(column)}' must hold status labels)")
    return labels


def series_from_wide(frame, truth_label: str = "truth", markers: tuple = (), source: str = "the table") -> Series:
    """Read a wide table (module docstring: a DataFrame, or a dict of equal-length arrays) into a :class:`Series`.

    ``source`` (already :func:`~vestim.errors.shown`) names the table in the one-line
    :class:`~vestim.errors.InputError` for a table without ``t`` or with a column that does
    not hold what its name says (text in an estimate, a list in a status).
    """
    columns = list(frame)
    if "t" not in columns:
        raise InputError(f"{source}: damaged output (no column 't')")
    truth = {state: _numeric(frame, state, source) for state in ESTIMATE_FIELDS if state in columns}
    estimators: dict = {}
    for column in columns:
        if ESTIMATOR_SEPARATOR not in column:
            continue
        name, part = column.split(ESTIMATOR_SEPARATOR, 1)
        entry = estimators.setdefault(name, {"states": {}, "status": None, "extras": {}, "std": {}})
        if part == "status":
            entry["status"] = _labels(frame, column, source)
        elif part.endswith("_hat") and part[: -len("_hat")] in ESTIMATE_FIELDS:
            entry["states"][part[: -len("_hat")]] = _numeric(frame, column, source)
        elif part in STD_COLUMNS:
            state = part[: -len("_std")]
            entry["std"]["sideslip" if state == "beta" else state] = _numeric(frame, column, source)
        elif part not in ("beta_hat", *LABEL_COLUMNS):  # the sideslip is derived from vx, vy; the label columns are not series
            entry["extras"][part] = _numeric(frame, column, source)
    inputs = {}
    for title, prefixes in INPUT_GROUPS.items():
        group = {
            column: _numeric(frame, column, source)
            for column in columns
            if ESTIMATOR_SEPARATOR not in column and not column.startswith("mu_hat") and any(column == p or column == f"{p}_measured" or (p.endswith("_") and column.startswith(p)) for p in prefixes)
        }
        if group:
            inputs[title] = group
    return Series(
        t=_numeric(frame, "t", source),
        truth=truth,
        estimators={name: EstimatorSeries(**entry) for name, entry in estimators.items()},
        inputs=inputs,
        truth_label=truth_label,
        markers=tuple(markers),
    )


__all__ = ["EXTRA_GROUPS", "EstimatorSeries", "INPUT_GROUPS", "Series", "estimate_column", "series_from_wide"]
