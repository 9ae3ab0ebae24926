"""Recorded drives: the :class:`Log` type, reading a log file into our schema, and its input checks.

A log in **our schema** (ISO 8855, SI) has the columns

- required: ``t`` [s], ``ax``, ``ay`` [m/s^2], ``yaw_rate`` [rad/s], ``omega_fl``,
  ``omega_fr``, ``omega_rl``, ``omega_rr`` [rad/s], ``steer`` [rad, front road-wheel angle];
- optional: ``mu_fl`` .. ``mu_rr`` [-] (else the vehicle's nominal friction), and a
  reference ``vx``, ``vy`` [m/s].

Foreign logs are mapped with a column map (:mod:`vestim.io.columns`); the file formats are
read by :mod:`vestim.io.readers`; the checks against the vehicle are in
:mod:`vestim.io.log_checks`.  Wheel speeds a column map synthesizes need the vehicle model:
:func:`read_log` only records them (:attr:`Log.synthesize`), and
:func:`vestim.pipeline.sources.load_log` computes them.

Every problem is an :class:`~vestim.errors.InputError` with a one-line message that
names the file, the column and the row.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vestim.errors import InputError, VestimWarning, shown
from vestim.io.columns import UNITS, ColumnMap, ColumnSpec, load_column_map, unit_fits
from vestim.io.log_checks import check_consistency, check_wheel_speed_units
from vestim.io.readers import RawTable, has_own_times, iter_table, numeric, read_table, release_arrow_memory
from vestim.io.signals import align
from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED, WHEELS

__all__ = [
    "MAX_MISSING",
    "STEER_LIMIT",
    "YAW_RATE_LIMIT",
    "ColumnMap",
    "ColumnSpec",
    "Log",
    "check_consistency",
    "check_log",
    "check_log_part",
    "check_wheel_speed_units",
    "iter_log",
    "load_column_map",
    "read_log",
]

#: Default largest fraction of samples with a missing measurement before a log is refused.
MAX_MISSING = 0.2
#: A road-wheel angle beyond this [rad] is taken for degrees or a steering-wheel angle.
STEER_LIMIT = math.pi / 2
#: A yaw rate beyond this [rad/s] is taken for deg/s.
YAW_RATE_LIMIT = 5.0
#: The largest magnitude (SI) a value of each kind of signal can have: beyond it a value is a broken
#: sample or a unit mistake, refused before it overflows a sum (m/s^2: 100 g; m/s; rad/s; friction).
SIGNAL_LIMITS = {
    "ax": 1e3, "ay": 1e3, "vx": 1e3, "vy": 1e3,
    **{f"omega_{wheel}": 1e4 for wheel in WHEELS}, **{f"mu_{wheel}": 1e2 for wheel in WHEELS},
}  # fmt: skip
#: A time [s] beyond this (3,000 years after 1970) is not in seconds: epoch seconds (about 1.7e9) are well below.
TIME_LIMIT = 1e11
#: A median time step [s] above this (a log slower than 1 Hz) is not in seconds.
MAX_TIME_STEP = 1.0
#: A median time step [s] from this to :data:`MAX_TIME_STEP` is warned about: 1 Hz in seconds is 1 kHz in ms.
SLOW_TIME_STEP = 0.5
#: The time units a time not in seconds is offered as, with their factor to seconds (the first that gives a plausible time is named).
TIME_UNITS = (("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9))
#: A median time step [s] a log is expected to have at most, for naming its unit (10 Hz).
PLAUSIBLE_TIME_STEP = 0.1


@dataclass(frozen=True)
class Log:
    """A recorded drive in our schema (SI, ISO 8855): column name -> float64 array."""

    columns: dict
    source: str
    #: Signals the column map asks to synthesize (``omega_*``, free rolling) and that are not
    #: in :attr:`columns` yet: while any are, the log is incomplete and not yet checked.
    synthesize: tuple[str, ...] = ()
    #: The file's row (0 = the first data row) of the first sample: a part of a log (:func:`iter_log`) starts later.
    first_row: int = 0

    @property
    def has_reference(self) -> bool:
        return "vx" in self.columns or "vy" in self.columns

    def __len__(self) -> int:
        return int(self.columns["t"].size)

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.columns)

    @classmethod
    def from_pandas(cls, frame, source: str = "<DataFrame>") -> "Log":
        """A log from a DataFrame in vestim's schema (checked like a file)."""
        missing = [name for name in LOG_REQUIRED if name not in frame.columns]
        if missing:
            raise InputError(f"{shown(source)}: missing column '{missing[0]}'")
        columns = {}
        for name in LOG_REQUIRED + LOG_OPTIONAL:
            if name in frame.columns:
                values = frame[name]
                try:
                    columns[name] = values.to_numpy(dtype=float)
                except (TypeError, ValueError):
                    row = int(np.flatnonzero(pd_to_numeric_failures(values))[0])
                    raise InputError(f"{shown(source)}: column '{shown(name)}', row {row + 1}: {shown(repr(values.iloc[row]))} is not a number") from None
        log = cls(columns=columns, source=source)
        check_log(log)
        return log


def pd_to_numeric_failures(values) -> np.ndarray:
    """Mask of the entries of a pandas Series that are not numbers (and not empty)."""
    import pandas as pd

    numbers = pd.to_numeric(values, errors="coerce")
    return (numbers.isna() & values.notna()).to_numpy()


def read_log(path: str | Path, columns: ColumnMap | None = None, wheel_radius: float | None = None) -> Log:
    """Read a log file (CSV, Parquet, MF4/MDF, or a folder of signal files) into our schema.

    Parameters
    ----------
    path : path
        The log.
    columns : ColumnMap, optional
        How our signals are named and scaled in the file (default: our own names, SI).
    wheel_radius : float, optional
        [m] to convert wheel speeds given as circumferential speed (km/h, m/s, mph).

    Returns
    -------
    Log
        Checked with :func:`check_log`; except when the column map synthesizes wheel speeds:
        then they are listed in :attr:`Log.synthesize`, absent from the columns, and the log
        is not checked yet (:func:`vestim.pipeline.sources.load_log` completes and checks it).
    """
    path, column_map, specs = _prepare(path, columns)
    own_times = has_own_times(path)
    log = _converted(path, read_table(path, _wanted(specs, own_times), column_map.log), column_map, specs, wheel_radius)
    if log.columns["t"].size == 0:
        raise InputError(f"{shown(path)}: no data rows")
    if not log.synthesize:
        check_log(log)
    release_arrow_memory()
    return log


#: Samples per part of a log read, estimated and written a part at a time (the memory of a pass over a long log:
#: 65,536 rows of 15 columns are 8 MB): the one size of a log's part, wherever a log goes in parts.
PART_SAMPLES = 65_536


def iter_log(path: str | Path, columns: ColumnMap | None = None, wheel_radius: float | None = None, rows: int = PART_SAMPLES) -> Iterator[Log]:
    """A log file in our schema a part of about ``rows`` samples at a time (:attr:`Log.first_row`), unchecked.

    The parts of :func:`read_log`'s log, read as they are needed (CSV and Parquet; MF4/MDF
    files and folders are read whole, then cut: :func:`vestim.io.readers.iter_table`), so a
    pass over a long log holds one part.  Each part is converted to SI; checking them (with
    :func:`check_log_part`) is the caller's.  A file without data rows gives one empty part.
    """
    path, column_map, specs = _prepare(path, columns)
    if _aligned(path, column_map, specs):  # signals at their own times: aligned whole, then cut
        log = _converted(path, read_table(path, _wanted(specs, has_own_times(path)), column_map.log), column_map, specs, wheel_radius)
        for start in range(0, max(len(log), 1), rows):
            yield Log(columns={name: values[start : start + rows] for name, values in log.columns.items()}, source=log.source, synthesize=log.synthesize, first_row=start)
        return
    for raw in iter_table(path, _wanted(specs, False), rows):
        yield _converted(path, raw, column_map, specs, wheel_radius)


def _prepare(path, columns: ColumnMap | None):
    path = Path(path)
    column_map = ColumnMap() if columns is None else columns
    if not path.exists():
        raise InputError(f"{shown(path)}: log file not found")
    return path, column_map, {signal: column_map.spec(signal) for signal in LOG_REQUIRED + LOG_OPTIONAL}


def _wanted(specs: dict, own_times: bool) -> set:
    """The source names to read (a log whose signals have their own times: those the column map names; it has no time column)."""
    if own_times:
        return {spec.name for signal, spec in specs.items() if spec.name is not None and signal != "t" and spec.name != signal}
    return {spec.name for spec in specs.values() if spec.name is not None}


def _aligned(path: Path, column_map: ColumnMap, specs: dict) -> bool:
    """Whether a log's signals are put on one time base (:mod:`vestim.io.signals`): their own times, a union table, a rate or a delay."""
    settings = column_map.log
    return has_own_times(path) or settings.layout == "union" or settings.rate is not None or any(spec.delay != 0.0 for spec in specs.values())


def _converted(path: Path, raw: RawTable, column_map: ColumnMap, specs: dict, wheel_radius: float | None) -> Log:
    """The columns of ``raw`` (a file, or a part of one) in our schema and units (aligned on one time base where :func:`_aligned`)."""
    if _aligned(path, column_map, specs):
        return _aligned_log(path, raw, column_map, specs, wheel_radius)
    result = {}
    for signal, spec in specs.items():
        if spec.synthesize is not None:
            continue
        source_values = _source_column(path, raw, column_map, signal, spec)
        if source_values is not None:
            result[signal] = _to_si(path, signal, spec, numeric(path, spec.name, signal, source_values, raw.first_row), wheel_radius)
    if raw.deferred_error is not None:  # the fast reader failed but every column parsed as numbers
        raise InputError(f"{shown(path)}: not a readable CSV table ({shown(raw.deferred_error)})")
    if not result:
        raise InputError(f"{shown(path)}: no data rows")
    synthesize = tuple(signal for signal, spec in specs.items() if spec.synthesize is not None)
    return Log(columns=result, source=str(path), synthesize=synthesize, first_row=raw.first_row)


def _aligned_log(path: Path, raw: RawTable, column_map: ColumnMap, specs: dict, wheel_radius: float | None) -> Log:
    """A log whose signals come at their own times (or are moved by a delay) as our schema on one time base (:func:`vestim.io.signals.align`)."""
    if raw.deferred_error is not None:
        raise InputError(f"{shown(path)}: not a readable CSV table ({shown(raw.deferred_error)})")
    wanted = {signal: spec for signal, spec in specs.items() if spec.synthesize is None and signal != "t"}
    if raw.series is not None:
        if "t" in column_map.specs:
            raise InputError(f"{shown(column_map.source)}: columns.t: a CAN log's, ROS 2 bag's or MCAP file's time is its messages'; remove the [columns.t] table")
        series = {}
        for signal, spec in wanted.items():
            if spec.name not in raw.series:
                if signal in LOG_REQUIRED:
                    where = "" if column_map.source == "<identity>" else f", mapped in {shown(column_map.source)}"
                    raise InputError(f"{shown(path)}: no samples of '{shown(spec.name)}' ({signal}{where}) in the log")
                continue
            times, values = raw.series[spec.name]
            spec = _with_source_unit(path, signal, spec, (raw.units or {}).get(spec.name))
            series[signal] = (times, _to_si(path, signal, spec, values, wheel_radius))
    else:
        time_values = _source_column(path, raw, column_map, "t", specs["t"])
        times = _to_si(path, "t", specs["t"], numeric(path, specs["t"].name, "t", time_values, raw.first_row), None)
        series = {}
        for signal, spec in wanted.items():
            values = _source_column(path, raw, column_map, signal, spec)
            if values is not None:
                series[signal] = (times, _to_si(path, signal, spec, numeric(path, spec.name, signal, values, raw.first_row), wheel_radius))
    required = tuple(signal for signal in LOG_REQUIRED if signal in series)
    base, columns = align(series, {s: specs[s].method for s in series}, {s: specs[s].delay for s in series}, required, column_map.log.rate, str(path))
    synthesize = tuple(signal for signal, spec in specs.items() if spec.synthesize is not None)
    return Log(columns={"t": base, **columns}, source=str(path), synthesize=synthesize)


def _with_source_unit(path: Path, signal: str, spec: ColumnSpec, unit: str | None) -> ColumnSpec:
    """``spec`` with the unit a CAN database gives its signal, where the column map gives none (an empty unit: SI)."""
    if spec.unit is not None or not unit:
        return spec
    if unit not in UNITS:
        raise InputError(f"{shown(path)}: '{shown(spec.name)}' ({signal}) is in '{shown(unit)}' in the database, a unit vestim does not know: give unit in the column map")
    if not unit_fits(signal, unit):
        raise InputError(f"{shown(path)}: '{shown(spec.name)}' ({signal}) is in '{shown(unit)}' in the database, not a unit {signal} can be in: map another signal, or give unit in the column map")
    return replace(spec, unit=unit)


def _source_column(path: Path, raw: RawTable, column_map: ColumnMap, signal: str, spec: ColumnSpec):
    """The raw values of one of our signals; None for a missing optional one."""
    if signal == "t" and spec.name not in raw.columns and raw.time is not None:
        return raw.time  # MDF: the master channel is the time
    if spec.name in raw.columns:
        return raw.columns[spec.name]
    if signal in LOG_REQUIRED:
        hint = " (map your names with a column map)" if column_map.source == "<identity>" else f" (mapped to '{shown(spec.name)}' in {shown(column_map.source)})"
        raise InputError(f"{shown(path)}: missing column '{shown(spec.name)}'{hint}")
    return None


def _to_si(path: Path, signal: str, spec: ColumnSpec, values: np.ndarray, wheel_radius: float | None) -> np.ndarray:
    """A source column in our units and signs (unit, sign, scale, steering ratio of its spec)."""
    factor = spec.sign * spec.scale
    if spec.unit is not None:
        kind, unit_factor = UNITS[spec.unit]
        factor *= unit_factor
        if signal.startswith("omega_") and kind == "speed":
            if wheel_radius is None:
                raise InputError(f"{shown(path)}: column '{shown(spec.name)}' is a speed in {spec.unit}; converting it to rad/s needs the vehicle's wheel radius")
            factor /= wheel_radius
    if spec.steering_ratio is not None:
        factor /= spec.steering_ratio
    if factor == 1.0:
        return values
    with np.errstate(over="ignore"):  # a value that overflows is infinite: check_log_part refuses it, naming its row
        return values * factor


def check_log(log: Log) -> None:
    """Refuse logs whose time, units or signs look wrong (one-line :class:`InputError`)."""
    check_log_part(log)
    if log.columns["t"].size < 2:
        raise InputError(f"{shown(log.source)}: a log needs at least two samples, got {log.columns['t'].size}")


def check_log_part(log: Log, previous_time: float | None = None) -> None:
    """:func:`check_log` on a part of a log (:func:`iter_log`): ``previous_time`` [s] is the last time of the part before it.

    Rows are named as the file numbers them (from :attr:`Log.first_row`).
    """
    path, first = shown(log.source), log.first_row
    t = log.columns["t"]
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"{path}: column 't', row {first + bad[0] + 1}: time is missing or not finite")
    steps = np.diff(t) if previous_time is None else np.diff(t, prepend=previous_time)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        row = bad[0] + (1 if previous_time is None else 0)  # within t
        before = t[row - 1] if row > 0 else previous_time
        raise InputError(f"{path}: column 't', row {first + row + 1}: time {t[row]:.9g} s is not after the previous {before:.9g} s (time must increase strictly)")
    steer = log.columns["steer"]
    if np.nanmax(np.abs(steer), initial=0.0) > STEER_LIMIT:
        row = int(np.nanargmax(np.abs(steer)))
        raise InputError(
            f"{path}: column 'steer', row {first + row + 1}: {steer[row]:.4g} rad is beyond 90 deg: it looks like degrees or a steering-wheel "
            "angle (map it in a column map: unit = \"deg\", steering_ratio)"
        )
    yaw_rate = log.columns["yaw_rate"]
    if np.nanmax(np.abs(yaw_rate), initial=0.0) > YAW_RATE_LIMIT:
        row = int(np.nanargmax(np.abs(yaw_rate)))
        raise InputError(f"{path}: column 'yaw_rate', row {first + row + 1}: {yaw_rate[row]:.4g} rad/s looks like deg/s (map it in a column map: unit = \"deg/s\")")
    if previous_time is None:
        _check_time_unit(path, t, steps)
    for name, values in log.columns.items():
        if name != "t" and np.any(np.isinf(values)):
            row = int(np.flatnonzero(np.isinf(values))[0])
            raise InputError(f"{path}: column '{name}', row {first + row + 1}: value is infinite")
        limit = SIGNAL_LIMITS.get(name)
        if limit is not None and np.nanmax(np.abs(values), initial=0.0) > limit:
            row = int(np.nanargmax(np.abs(values)))
            raise InputError(
                f"{path}: column '{name}', row {first + row + 1}: {values[row]:.4g} is beyond any physical value (|{name}| <= {limit:g} in SI units): "
                "a broken sample or a unit mistake"
            )


def _check_time_unit(path: str, t: np.ndarray, steps: np.ndarray) -> None:
    """Refuse a time column that is not in seconds, naming the likely unit; warn about a slow one (:data:`SLOW_TIME_STEP`).

    Not in seconds: a first time beyond :data:`TIME_LIMIT`, or a median step above :data:`MAX_TIME_STEP`.
    """
    if abs(t[0]) > TIME_LIMIT:
        unit = next((name for name, factor in TIME_UNITS if abs(t[0]) * factor <= TIME_LIMIT), TIME_UNITS[-1][0])
        raise InputError(f"{path}: column 't', row 1: time {t[0]:.6g} s is not in seconds ({unit} since 1970?): map it in a column map: unit = \"{unit}\"")
    if steps.size == 0:
        return
    step = float(np.median(steps))
    if step > MAX_TIME_STEP:
        unit = next((name for name, factor in TIME_UNITS if step * factor <= PLAUSIBLE_TIME_STEP), TIME_UNITS[-1][0])
        raise InputError(f"{path}: column 't' has a median step of {step:.6g} s: it looks like {unit}, not seconds (map it in a column map: unit = \"{unit}\")")
    if step >= SLOW_TIME_STEP:
        warnings.warn(
            f"{path}: column 't' has a median step of {step:.6g} s ({1 / step:.3g} Hz), slow for the estimators; if it is in ms "
            "(1 kHz), map it in a column map: unit = \"ms\"",
            VestimWarning, stacklevel=3,
        )  # fmt: skip
