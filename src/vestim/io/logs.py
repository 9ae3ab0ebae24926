"""Recorded drives: reading CSV, Parquet, MF4 and folders of signal files; column maps; checks.

A log in **our schema** (ISO 8855, SI) has the columns

- required: ``t`` [s], ``ax``, ``ay`` [m/s^2], ``yaw_rate`` [rad/s], ``omega_fl``,
  ``omega_fr``, ``omega_rl``, ``omega_rr`` [rad/s], ``steer`` [rad, front road-wheel angle];
- optional: ``mu_fl`` .. ``mu_rr`` [-] (else the vehicle's nominal friction), and a
  reference ``vx``, ``vy`` [m/s].

Foreign logs are mapped with a **column map** (TOML), one table per signal::

    [columns.yaw_rate]
    name = "YawRate"      # the source column (or signal file) name
    unit = "deg/s"        # converted to SI
    sign = -1             # e.g. an SAE (y to the right) log
    [columns.steer]
    name = "SteeringWheelAngle"
    unit = "deg"
    steering_ratio = 15.8 # steering-wheel angle / road-wheel angle
    [columns.omega_fl]
    name = "WheelSpeedFL"
    unit = "km/h"         # a wheel's circumferential speed: divided by the vehicle's wheel radius
    [columns.omega_rl]
    synthesize = "free-rolling"   # no wheel speeds: from the reference vx and the measured yaw rate

Every problem is an :class:`~vestim.errors.InputError` with a one-line message that
names the file, the column and the row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vestim.errors import InputError
from vestim.physics.model import WHEELS
from vestim.checks import read_toml

#: Columns every log needs, and the optional ones.
REQUIRED = ("t", "ax", "ay", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer")
OPTIONAL = ("mu_fl", "mu_fr", "mu_rl", "mu_rr", "vx", "vy")
#: Default largest fraction of samples with a missing measurement before a log is refused.
MAX_MISSING = 0.2
#: A road-wheel angle beyond this [rad] is taken for degrees or a steering-wheel angle.
STEER_LIMIT = math.pi / 2
#: A yaw rate beyond this [rad/s] is taken for deg/s.
YAW_RATE_LIMIT = 5.0
#: Wheel speeds whose scale differs from the vehicle speed by more than this are refused.
WHEEL_SCALE_TOLERANCE = 0.06
#: Window [s] over which wheel-speed changes are compared with the integral of ax.
WHEEL_CHECK_WINDOW = 0.5
#: Fewest usable samples for a consistency check; fewer and the check is skipped.
CONSISTENCY_MIN_SAMPLES = 50
#: Bytes per block when streaming a CSV file.
CSV_BLOCK_BYTES = 16 << 20
#: Log file formats by suffix.
CSV_SUFFIXES = (".csv", ".txt")
PARQUET_SUFFIXES = (".parquet", ".pq")
MDF_SUFFIXES = (".mf4", ".mdf", ".dat")

#: Units: name -> (kind, factor to SI).  "speed" on a wheel means its circumferential speed.
UNITS = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
    "m/s^2": ("acceleration", 1.0), "m/s2": ("acceleration", 1.0), "g": ("acceleration", 9.80665),
    "rad/s": ("rate", 1.0), "deg/s": ("rate", math.pi / 180.0), "rpm": ("rate", 2.0 * math.pi / 60.0),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0),
    "m/s": ("speed", 1.0), "km/h": ("speed", 1.0 / 3.6), "kph": ("speed", 1.0 / 3.6), "mph": ("speed", 0.44704),
    "-": ("ratio", 1.0), "1": ("ratio", 1.0),
}  # fmt: skip
_KINDS = {
    "t": ("time",), "ax": ("acceleration",), "ay": ("acceleration",), "yaw_rate": ("rate",),
    "steer": ("angle",), "vx": ("speed",), "vy": ("speed",),
    **{f"omega_{w}": ("rate", "speed") for w in WHEELS}, **{f"mu_{w}": ("ratio",) for w in WHEELS},
}  # fmt: skip
_SPEC_KEYS = {"name", "unit", "sign", "scale", "steering_ratio", "synthesize"}
SYNTHESIZE_FREE_ROLLING = "free-rolling"


@dataclass(frozen=True)
class ColumnSpec:
    """Where one of our signals comes from in a foreign log."""

    name: str | None  # source column; None when synthesized
    unit: str | None = None  # one of UNITS; None: already SI
    sign: float = 1.0  # +1 or -1
    scale: float = 1.0  # extra factor
    steering_ratio: float | None = None  # steer only: steering-wheel angle / road-wheel angle
    synthesize: str | None = None  # omega_* only: "free-rolling"


@dataclass(frozen=True)
class ColumnMap:
    """Signal name (ours) -> :class:`ColumnSpec`; signals not listed are read by their own name."""

    specs: dict = field(default_factory=dict)
    source: str = "<identity>"

    def spec(self, signal: str) -> ColumnSpec:
        return self.specs.get(signal, ColumnSpec(name=signal))


def load_column_map(path: str | Path) -> ColumnMap:
    """Read and validate a column map (TOML)."""
    path = Path(path)
    data = read_toml(path, "column map")
    unknown = sorted(set(data) - {"columns"})
    if unknown:
        raise InputError(f"{path}: unknown table or key '{unknown[0]}' (expected [columns.<signal>] tables)")
    columns = data.get("columns", {})
    if not isinstance(columns, dict):
        raise InputError(f"{path}: 'columns' must be a table")
    specs = {}
    for signal, table in columns.items():
        where = f"{path}: columns.{signal}"
        if signal not in _KINDS:
            raise InputError(f"{where}: unknown signal '{signal}' (known: {', '.join(REQUIRED + OPTIONAL)})")
        if not isinstance(table, dict):
            raise InputError(f"{where} must be a table with at least 'name'")
        unknown = sorted(set(table) - _SPEC_KEYS)
        if unknown:
            raise InputError(f"{where}: unknown key '{unknown[0]}'")
        synthesize = table.get("synthesize")
        if synthesize is not None:
            if not signal.startswith("omega_") or synthesize != SYNTHESIZE_FREE_ROLLING:
                raise InputError(f"{where}: synthesize = \"{SYNTHESIZE_FREE_ROLLING}\" is available for wheel speeds only")
            if "name" in table:
                raise InputError(f"{where}: give either 'name' or 'synthesize', not both")
            specs[signal] = ColumnSpec(name=None, synthesize=synthesize)
            continue
        name = table.get("name")
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: 'name' must be the source column name")
        unit = table.get("unit")
        if unit is not None:
            if unit not in UNITS:
                raise InputError(f"{where}: unknown unit '{unit}' (known: {', '.join(UNITS)})")
            if UNITS[unit][0] not in _KINDS[signal]:
                raise InputError(f"{where}: unit '{unit}' is a {UNITS[unit][0]}, not a {' or '.join(_KINDS[signal])}")
        sign = table.get("sign", 1)
        if sign not in (1, -1) or isinstance(sign, bool):
            raise InputError(f"{where}: sign must be 1 or -1, got {sign!r}")
        scale = table.get("scale", 1.0)
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale == 0:
            raise InputError(f"{where}: scale must be a non-zero number, got {scale!r}")
        ratio = table.get("steering_ratio")
        if ratio is not None:
            if signal != "steer":
                raise InputError(f"{where}: steering_ratio applies to steer only")
            if isinstance(ratio, bool) or not isinstance(ratio, (int, float)) or not math.isfinite(ratio) or ratio <= 0:
                raise InputError(f"{where}: steering_ratio must be a positive number, got {ratio!r}")
        specs[signal] = ColumnSpec(name=name, unit=unit, sign=float(sign), scale=float(scale), steering_ratio=None if ratio is None else float(ratio))
    return ColumnMap(specs=specs, source=str(path))


# --- reading raw tables ----------------------------------------------------------------------


def _read_csv(path: Path, wanted: set[str]):
    import pyarrow as pa
    import pyarrow.csv

    try:
        with open(path, "rb") as handle:
            head = handle.read(4096)
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    if not head.strip():
        raise InputError(f"{path}: empty file")
    try:
        header = head.splitlines()[0].decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    import csv

    try:
        names = next(csv.reader([header]))
    except (csv.Error, StopIteration):
        names = []
    duplicated = sorted({name for name in names if names.count(name) > 1})
    if duplicated:
        raise InputError(f"{path}: column '{duplicated[0]}' appears more than once in the header")
    present = [name for name in names if name in wanted]
    numbers = {name: pa.float64() for name in present}
    try:
        # fast path: stream record batches straight into float64 arrays, one column at a time
        reader = pyarrow.csv.open_csv(
            path,
            read_options=pyarrow.csv.ReadOptions(block_size=CSV_BLOCK_BYTES),
            convert_options=pyarrow.csv.ConvertOptions(include_columns=present, column_types=numbers),
        )
        chunks = {name: [] for name in present}
        for batch in reader:
            for name in present:
                chunks[name].append(batch.column(name).to_numpy(zero_copy_only=False))
        columns = {}
        for name in present:
            columns[name] = np.concatenate(chunks.pop(name)) if chunks[name] else np.empty(0)
        return columns, names
    except pa.ArrowException as error:
        first_error = (str(error).splitlines() or [type(error).__name__])[0]
    # a value is not a number (or the table is broken): read as text so that _numeric names the row
    try:
        table = pyarrow.csv.read_csv(
            path,
            convert_options=pyarrow.csv.ConvertOptions(include_columns=present, column_types={name: pa.string() for name in present}),
        )
    except pa.ArrowException as error:
        raise InputError(f"{path}: not a readable CSV table ({(str(error).splitlines() or [type(error).__name__])[0]})") from None
    columns = {name: table.column(name) for name in table.column_names}
    columns["__csv_error__"] = first_error
    return columns, names


def _read_parquet(path: Path, wanted: set[str]):
    import pyarrow as pa
    import pyarrow.parquet

    try:
        parquet = pyarrow.parquet.ParquetFile(path)
        names = parquet.schema_arrow.names
        duplicated = sorted({name for name in names if names.count(name) > 1})
        if duplicated:
            raise InputError(f"{path}: column '{duplicated[0]}' appears more than once")
        columns = {}
        for name in names:
            if name in wanted:  # one column at a time keeps the peak memory near the arrays themselves
                column = parquet.read(columns=[name]).column(0)
                numeric = pa.types.is_integer(column.type) or pa.types.is_floating(column.type) or pa.types.is_null(column.type)
                if numeric:
                    columns[name] = column.to_numpy().astype(float, copy=False)  # may be read-only: columns are not modified
                else:
                    columns[name] = column
    except (pa.ArrowException, OSError) as error:
        raise InputError(f"{path}: not a readable Parquet file ({(str(error).splitlines() or [type(error).__name__])[0]})") from None
    return columns, names


def _read_mdf(path: Path, wanted: set[str]):
    try:
        from asammdf import MDF
    except ImportError:
        raise InputError(f'{path}: reading MF4/MDF needs the optional extra: pip install "vestim[mdf]"') from None
    try:
        mdf = MDF(path)
    except Exception as error:  # asammdf raises many kinds on a bad file
        raise InputError(f"{path}: not a readable MDF file ({str(error).splitlines()[0] if str(error) else type(error).__name__})") from None
    names = sorted(mdf.channels_db)
    present = [name for name in names if name in wanted]
    if not present:
        return {}, names
    # the fastest of the wanted channels gives the time base; the others are interpolated onto it
    lengths = {name: len(mdf.get(name).timestamps) for name in present}
    base = max(lengths, key=lengths.get)
    frame = mdf.to_dataframe(channels=present, raster=base, time_from_zero=False)
    columns = {name: frame[name].to_numpy(dtype=float) for name in present}
    columns["__time__"] = frame.index.to_numpy(dtype=float)
    return columns, names + ["__time__"]


def _read_folder(path: Path, wanted: set[str]):
    """A folder of one-column text files, each a signal named by its file stem."""
    files = {item.stem: item for item in sorted(path.iterdir()) if item.suffix == ".txt"}
    columns = {}
    for name in sorted(set(files) & wanted):
        try:
            columns[name] = np.loadtxt(files[name], dtype=float, ndmin=1)
        except (ValueError, OSError) as error:
            raise InputError(f"{files[name]}: not a column of numbers ({str(error).splitlines()[0]})") from None
    lengths = {len(values) for values in columns.values()}
    if len(lengths) > 1:
        raise InputError(f"{path}: the signal files have different lengths ({sorted(lengths)})")
    return columns, list(files)


def _numeric(path: Path, source_name: str, signal: str, values) -> np.ndarray:
    """A source column as float64; a non-number names the column and the row."""
    import pyarrow as pa

    if isinstance(values, np.ndarray):
        return values if values.dtype == np.float64 else values.astype(float)
    if pa.types.is_integer(values.type) or pa.types.is_floating(values.type) or pa.types.is_null(values.type):
        return values.to_numpy(zero_copy_only=False).astype(float, copy=False)
    import pandas as pd

    text = pd.Series(values.cast(pa.string()).to_numpy(zero_copy_only=False), dtype=object)
    numbers = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
    stripped = text.str.strip()
    blank = text.isna() | stripped.isin(["", "nan", "NaN", "NA"])
    bad = np.flatnonzero(np.isnan(numbers) & ~blank.to_numpy())
    if bad.size:
        row = int(bad[0])
        item = str(text.iloc[row])
        shown = item if len(item) <= 30 else item[:27] + "..."
        label = f"'{source_name}'" if source_name == signal else f"'{source_name}' ({signal})"
        raise InputError(f"{path}: column {label}, row {row + 1}: {shown!r} is not a number")
    return numbers


@dataclass(frozen=True)
class Log:
    """A recorded drive in our schema (SI, ISO 8855): column name -> float64 array."""

    columns: dict
    source: str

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
        missing = [name for name in REQUIRED if name not in frame.columns]
        if missing:
            raise InputError(f"{source}: missing column '{missing[0]}'")
        columns = {}
        for name in REQUIRED + OPTIONAL:
            if name in frame.columns:
                values = frame[name]
                try:
                    columns[name] = values.to_numpy(dtype=float)
                except (TypeError, ValueError):
                    row = int(np.flatnonzero(pd_to_numeric_failures(values))[0])
                    raise InputError(f"{source}: column '{name}', row {row + 1}: {values.iloc[row]!r} is not a number") from None
        log = cls(columns=columns, source=source)
        check_log(log)
        return log


def pd_to_numeric_failures(values) -> np.ndarray:
    """Mask of the entries of a pandas Series that are not numbers (and not empty)."""
    import pandas as pd

    numbers = pd.to_numeric(values, errors="coerce")
    return (numbers.isna() & values.notna()).to_numpy()


def read_log(path: str | Path, columns: ColumnMap | None = None, wheel_radius: float | None = None, vehicle=None) -> Log:
    """Read a log file (CSV, Parquet, MF4/MDF, or a folder of signal files) into our schema.

    Parameters
    ----------
    path : path
        The log.
    columns : ColumnMap, optional
        How our signals are named and scaled in the file (default: our own names, SI).
    wheel_radius : float, optional
        [m] to convert wheel speeds given as circumferential speed (km/h, m/s, mph).
    vehicle : Vehicle, optional
        Needed for synthesized wheel speeds (geometry) and as the source of ``wheel_radius``.
    """
    path = Path(path)
    column_map = ColumnMap() if columns is None else columns
    if vehicle is not None and wheel_radius is None:
        wheel_radius = vehicle.wheel_radius
    if not path.exists():
        raise InputError(f"{path}: log file not found")
    wanted_signals = REQUIRED + OPTIONAL
    wanted = {column_map.spec(s).name for s in wanted_signals if column_map.spec(s).name is not None}
    suffix = path.suffix.lower()
    if path.is_dir():
        raw, names = _read_folder(path, wanted)
    elif suffix in PARQUET_SUFFIXES:
        raw, names = _read_parquet(path, wanted)
    elif suffix in MDF_SUFFIXES:
        raw, names = _read_mdf(path, wanted)
    elif suffix in CSV_SUFFIXES or suffix == "":
        raw, names = _read_csv(path, wanted)
    else:
        raise InputError(f"{path}: unknown log format '{suffix}' (CSV, Parquet, MF4/MDF or a folder of .txt signals)")

    result = {}
    for signal in wanted_signals:
        spec = column_map.spec(signal)
        if spec.synthesize is not None:
            continue
        if signal == "t" and spec.name not in raw and "__time__" in raw:
            source_values = raw["__time__"]  # MDF: the master channel is the time
        elif spec.name in raw:
            source_values = raw[spec.name]
        else:
            if signal in REQUIRED:
                hint = " (map your names with --columns)" if column_map.source == "<identity>" else f" (mapped to '{spec.name}' in {column_map.source})"
                raise InputError(f"{path}: missing column '{spec.name}'{hint}")
            continue
        values = _numeric(path, spec.name, signal, source_values)
        factor = spec.sign * spec.scale
        if spec.unit is not None:
            kind, unit_factor = UNITS[spec.unit]
            factor *= unit_factor
            if signal.startswith("omega_") and kind == "speed":
                if wheel_radius is None:
                    raise InputError(f"{path}: column '{spec.name}' is a speed in {spec.unit}; converting it to rad/s needs the vehicle's wheel radius")
                factor /= wheel_radius
        if spec.steering_ratio is not None:
            factor /= spec.steering_ratio
        result[signal] = values * factor if factor != 1.0 else values
    if "__csv_error__" in raw:  # the fast reader failed but every column parsed as numbers
        raise InputError(f"{path}: not a readable CSV table ({raw['__csv_error__']})")
    if not result or result["t"].size == 0:
        raise InputError(f"{path}: no data rows")

    for signal in wanted_signals:
        spec = column_map.spec(signal)
        if spec.synthesize == SYNTHESIZE_FREE_ROLLING:
            if vehicle is None:
                raise InputError(f"{column_map.source}: synthesized wheel speeds need the vehicle")
            if "vx" not in result:
                raise InputError(f"{path}: synthesized wheel speeds need a reference 'vx' column")
            result[signal] = free_rolling_wheel_speed(vehicle, signal.removeprefix("omega_"), result["vx"], result["yaw_rate"], result["steer"])
    log = Log(columns=result, source=str(path))
    check_log(log)
    _release_arrow_memory()
    return log


def _release_arrow_memory() -> None:
    """Hand the memory pyarrow's allocator kept after reading back to the system."""
    try:
        import pyarrow as pa

        pa.default_memory_pool().release_unused()
    except (ImportError, AttributeError):
        pass


def free_rolling_wheel_speed(vehicle, wheel: str, vx, yaw_rate, steer) -> np.ndarray:
    """Free-rolling wheel speed [rad/s] from a reference vx and the measured yaw rate (never vy).

    ``omega_i = V_x,i / R`` with the wheel-frame longitudinal velocity of a free-rolling wheel,
    ``V_x,i = (vx - r y_i) cos(delta_i)`` (the ``vy + r x_i`` term needs vy and is left out).
    """
    from vestim.physics.model import WHEEL_Y, kernel_parameters

    index = WHEELS.index(wheel)
    lateral_position = kernel_parameters(vehicle).vehicle[WHEEL_Y + index]  # the model's wheel positions
    wheel_steer = steer if index < 2 else 0.0
    return (vx - yaw_rate * lateral_position) * np.cos(wheel_steer) / vehicle.wheel_radius


def check_log(log: Log) -> None:
    """Refuse logs whose time, units or signs look wrong (one-line :class:`InputError`)."""
    path = log.source
    t = log.columns["t"]
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"{path}: column 't', row {bad[0] + 1}: time is missing or not finite")
    if t.size < 2:
        raise InputError(f"{path}: a log needs at least two samples, got {t.size}")
    steps = np.diff(t)
    bad = np.flatnonzero(~(steps > 0))
    if bad.size:
        row = bad[0] + 1
        raise InputError(f"{path}: column 't', row {row + 1}: time {t[row]:.9g} s is not after the previous {t[row - 1]:.9g} s (time must increase strictly)")
    steer = log.columns["steer"]
    if np.nanmax(np.abs(steer), initial=0.0) > STEER_LIMIT:
        row = int(np.nanargmax(np.abs(steer)))
        raise InputError(
            f"{path}: column 'steer', row {row + 1}: {steer[row]:.4g} rad is beyond 90 deg: it looks like degrees or a steering-wheel "
            "angle (map it with --columns: unit = \"deg\", steering_ratio)"
        )
    yaw_rate = log.columns["yaw_rate"]
    if np.nanmax(np.abs(yaw_rate), initial=0.0) > YAW_RATE_LIMIT:
        row = int(np.nanargmax(np.abs(yaw_rate)))
        raise InputError(f"{path}: column 'yaw_rate', row {row + 1}: {yaw_rate[row]:.4g} rad/s looks like deg/s (map it with --columns: unit = \"deg/s\")")
    for name, values in log.columns.items():
        if name != "t" and np.any(np.isinf(values)):
            row = int(np.flatnonzero(np.isinf(values))[0])
            raise InputError(f"{path}: column '{name}', row {row + 1}: value is infinite")


#: The consistency checks look at about this many evenly spaced samples of a long log.
CHECK_SAMPLES = 200_000


def _check_stride(count: int) -> int:
    return max(1, count // CHECK_SAMPLES)


def _mean_wheel_speed(log: Log, stride: int) -> np.ndarray:
    wheels = [log.columns[f"omega_{w}"][::stride] for w in WHEELS]
    with np.errstate(invalid="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows give NaN, which the checks skip
            return np.nanmean(np.column_stack(wheels), axis=1)


def check_wheel_speed_units(log: Log, wheel_radius: float) -> None:
    """Refuse wheel speeds whose scale says m/s, km/h, mph, rpm or deg/s rather than rad/s.

    With a reference ``vx`` in the log the scale is ``s = median(mean wheel speed * R / vx)``;
    without one it is the least-squares slope of the change of ``mean wheel speed * R`` over
    0.5 s windows against the integral of ``ax`` over the same windows (windows with at least
    0.5 m/s of speed change).  Wheel speeds in rad/s give ``s`` close to 1 (slip is a few
    percent); a unit mistake gives ``R`` (m/s), ``3.6 R`` (km/h) and so on.
    """
    stride = _check_stride(len(log))
    omega = _mean_wheel_speed(log, stride)
    t = log.columns["t"][::stride]
    if "vx" in log.columns:
        speed = log.columns["vx"][::stride]
        usable = np.isfinite(speed) & np.isfinite(omega) & (speed > 3.0)
        if np.count_nonzero(usable) < CONSISTENCY_MIN_SAMPLES:
            return
        scale = float(np.median(omega[usable] * wheel_radius / speed[usable]))
        evidence = "the reference vx"
    else:
        full_t, ax = log.columns["t"], log.columns["ax"]
        integral = np.concatenate(([0.0], np.cumsum(0.5 * (ax[1:] + ax[:-1]) * np.diff(full_t))))[::stride]
        ends = np.searchsorted(t, t + WHEEL_CHECK_WINDOW)
        inside = ends < t.size
        starts, ends = np.flatnonzero(inside), ends[inside]
        speed_change = integral[ends] - integral[starts]
        wheel_change = (omega[ends] - omega[starts]) * wheel_radius
        usable = np.isfinite(speed_change) & np.isfinite(wheel_change) & (np.abs(speed_change) > 0.5)
        if np.count_nonzero(usable) < CONSISTENCY_MIN_SAMPLES:
            return
        scale = float(np.sum(wheel_change[usable] * speed_change[usable]) / np.sum(speed_change[usable] ** 2))
        evidence = "the integral of ax"
    if abs(scale - 1.0) <= WHEEL_SCALE_TOLERANCE:
        return
    candidates = {"m/s": wheel_radius, "km/h": 3.6 * wheel_radius, "mph": 2.23694 * wheel_radius, "rpm": 60 / (2 * math.pi), "deg/s": 180 / math.pi}
    unit, expected = min(candidates.items(), key=lambda item: abs(math.log(scale / item[1])))
    if abs(scale / expected - 1.0) <= WHEEL_SCALE_TOLERANCE:
        raise InputError(
            f"{log.source}: columns 'omega_*' look like {unit}, not rad/s (wheel speed x radius / speed = {scale:.3f} from {evidence}); "
            f"map them with --columns: unit = \"{unit}\""
        )
    raise InputError(
        f"{log.source}: columns 'omega_*' disagree with the vehicle speed by a factor {scale:.3f} (from {evidence}): "
        "check their unit and the vehicle's wheel_radius"
    )


#: Below this median ratio of measured to kinematic yaw rate, steer is taken for degrees or a steering-wheel angle.
STEER_GAIN_LOW = 0.1
#: Above this median ratio of yaw rate to ay / v, the yaw rate is taken for deg/s.
YAW_RATIO_HIGH = 10.0


def check_consistency(log: Log, vehicle) -> None:
    """Refuse logs whose signals disagree in a way only a unit or sign mistake explains.

    - wheel speeds: see :func:`check_wheel_speed_units`;
    - yaw rate against ``ay / v`` in turns (deg/s reads about 57 times too large), and their signs;
    - steer against the kinematic yaw rate ``v delta / L`` (degrees, or a steering-wheel angle,
      read far too large), and their signs.
    """
    check_wheel_speed_units(log, vehicle.wheel_radius)
    stride = _check_stride(len(log))
    omega = _mean_wheel_speed(log, stride)
    speed = log.columns["vx"][::stride] if "vx" in log.columns else omega * vehicle.wheel_radius
    yaw_rate, ay, steer = (log.columns[name][::stride] for name in ("yaw_rate", "ay", "steer"))
    turning = np.isfinite(speed) & np.isfinite(yaw_rate) & np.isfinite(ay) & (speed > 5.0) & (np.abs(ay) > 1.0) & (np.abs(yaw_rate) > 0.02)
    if np.count_nonzero(turning) >= CONSISTENCY_MIN_SAMPLES:
        ratio = np.median(yaw_rate[turning] * speed[turning] / ay[turning])
        if ratio < 0:
            raise InputError(f"{log.source}: columns 'yaw_rate' and 'ay' have opposite signs in turns: one uses another axis convention (sign = -1 in --columns)")
        if ratio > YAW_RATIO_HIGH:
            raise InputError(f"{log.source}: column 'yaw_rate' is {ratio:.1f} times ay / speed in turns: it looks like deg/s (map it with --columns: unit = \"deg/s\")")
    steering = np.isfinite(speed) & np.isfinite(yaw_rate) & np.isfinite(steer) & (speed > 5.0) & (np.abs(steer) > 0.005) & (np.abs(yaw_rate) > 0.02)
    if np.count_nonzero(steering) >= CONSISTENCY_MIN_SAMPLES:
        gain = np.median(yaw_rate[steering] * vehicle.wheelbase / (speed[steering] * steer[steering]))
        if gain < 0:
            raise InputError(f"{log.source}: columns 'steer' and 'yaw_rate' have opposite signs: one uses another axis convention (sign = -1 in --columns)")
        if gain < STEER_GAIN_LOW:
            raise InputError(
                f"{log.source}: column 'steer' is {1 / gain:.0f} times the road-wheel angle the yaw rate implies: it looks like degrees or a "
                "steering-wheel angle (map it with --columns: unit = \"deg\", steering_ratio)"
            )
