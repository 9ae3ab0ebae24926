"""Column maps: how the signals of a foreign log are named, scaled and signed (TOML).

One table per signal of our schema (:data:`vestim.layout.LOG_REQUIRED`,
:data:`vestim.layout.LOG_OPTIONAL`)::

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

A synthesized signal is only recorded here; the wheel speeds themselves are computed with
the vehicle model by :func:`vestim.pipeline.sources.load_log`.

Signals at their own rates (CAN logs, ROS 2 bags, MCAP files, a table whose rows carry only
the signals sampled then) are aligned on one time base (:mod:`vestim.io.signals`); an
optional ``[log]`` table says how, and each signal may say how late it is::

    [log]
    dbc = "car.dbc"       # a CAN log's database (relative to this file)
    rate = 100.0          # Hz: the time base (default: the timestamps of the fastest of ax, ay, yaw_rate)
    layout = "union"      # a table whose rows hold only the signals sampled then (empty elsewhere)
    [columns.omega_fl]
    name = "WheelSpeeds.FL"   # CAN: message.signal of the DBC; ROS 2 / MCAP: topic.field.path
    delay = 0.04          # s: this signal's timestamps are 40 ms late (they are moved earlier)
    method = "hold"       # the last sample at or before each time (default "linear": interpolated)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from vestim.checks import first_unknown, is_number, read_toml, single_table
from vestim.constants import GRAVITY
from vestim.errors import InputError, shown
from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED, WHEELS

#: Units: name -> (kind, factor to SI).  "speed" on a wheel means its circumferential speed.
UNITS = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6), "ns": ("time", 1e-9),
    "m/s^2": ("acceleration", 1.0), "m/s2": ("acceleration", 1.0), "g": ("acceleration", GRAVITY),
    "rad/s": ("rate", 1.0), "deg/s": ("rate", math.pi / 180.0), "rpm": ("rate", 2.0 * math.pi / 60.0),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0),
    "m/s": ("speed", 1.0), "km/h": ("speed", 1.0 / 3.6), "kph": ("speed", 1.0 / 3.6), "mph": ("speed", 0.44704),
    "-": ("ratio", 1.0), "1": ("ratio", 1.0),
}  # fmt: skip
#: The unit kinds each signal of our schema accepts.
_KINDS = {
    "t": ("time",), "ax": ("acceleration",), "ay": ("acceleration",), "yaw_rate": ("rate",),
    "steer": ("angle",), "vx": ("speed",), "vy": ("speed",),
    **{f"omega_{w}": ("rate", "speed") for w in WHEELS}, **{f"mu_{w}": ("ratio",) for w in WHEELS},
}  # fmt: skip
_SPEC_KEYS = {"name", "unit", "sign", "scale", "steering_ratio", "synthesize", "delay", "method"}
#: How a signal is put on the time base: interpolated between its samples on either side, or its last sample held.
ALIGN_METHODS = ("linear", "hold")
#: The largest per-signal delay [s] a column map may give: beyond it the signal would describe another manoeuvre.
DELAY_LIMIT = 1.0
#: The keys of a column map's ``[log]`` table.
_LOG_KEYS = {"dbc", "rate", "layout"}
#: A table's layouts: one row per time (every signal on it), or rows holding only the signals sampled then.
LAYOUTS = ("rows", "union")
#: The time-base rates [Hz] a ``[log]`` table may ask for.
RATE_LIMITS = (1.0, 1e5)
#: A column map's ``scale`` must lie within these magnitudes: a factor beyond them is a typo, and would overflow the values.
SCALE_LIMITS = (1e-9, 1e9)
#: The one way of synthesizing a wheel speed: a free-rolling wheel at the reference vx.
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
    delay: float = 0.0  # s: how late the source's timestamps of this signal are (moved earlier by it)
    method: str = "linear"  # one of ALIGN_METHODS: how the signal goes onto the time base where it is aligned


@dataclass(frozen=True)
class LogSettings:
    """A column map's ``[log]`` table: how a log's signals are found and aligned on one time base."""

    dbc: Path | None = None  # a CAN log's database (DBC, or any format cantools reads)
    rate: float | None = None  # Hz; None: the timestamps of the fastest of ax, ay, yaw_rate
    layout: str = "rows"  # one of LAYOUTS


@dataclass(frozen=True)
class ColumnMap:
    """Signal name (ours) -> :class:`ColumnSpec`; signals not listed are read by their own name."""

    specs: dict = field(default_factory=dict)
    source: str = "<identity>"
    log: LogSettings = field(default_factory=LogSettings)

    def spec(self, signal: str) -> ColumnSpec:
        return self.specs.get(signal, ColumnSpec(name=signal))


def unit_fits(signal: str, unit: str) -> bool:
    """Whether ``unit`` (one of :data:`UNITS`) is of a kind ``signal`` of our schema takes."""
    return UNITS[unit][0] in _KINDS[signal]


def load_column_map(path: str | Path) -> ColumnMap:
    """Read and validate a column map (TOML)."""
    path = Path(path)
    data = read_toml(path, "column map")
    settings = _log_settings(path, data.pop("log", {}))
    columns = single_table(data, path, "columns", "[columns.<signal>] tables and a [log] table")
    specs = {signal: _column_spec(f"{shown(path)}: columns.{shown(signal)}", signal, table) for signal, table in columns.items()}
    return ColumnMap(specs=specs, source=str(path), log=settings)


def _log_settings(path: Path, table) -> LogSettings:
    """The ``[log]`` table, validated (its ``dbc`` resolved against the map's folder; the file itself is read with the log)."""
    where = f"{shown(path)}: log"
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table (dbc, rate, layout)")
    unknown = first_unknown(table, _LOG_KEYS)
    if unknown is not None:
        raise InputError(f"{where}: unknown key '{shown(unknown)}' (known: {', '.join(sorted(_LOG_KEYS))})")
    dbc = table.get("dbc")
    if dbc is not None and (not isinstance(dbc, str) or not dbc):
        raise InputError(f"{where}.dbc must be the path of a CAN database (relative to the column map)")
    rate = table.get("rate")
    if rate is not None and (not is_number(rate) or not RATE_LIMITS[0] <= rate <= RATE_LIMITS[1]):
        raise InputError(f"{where}.rate must be a rate of {RATE_LIMITS[0]:g} to {RATE_LIMITS[1]:g} Hz, got {shown(repr(rate))}")
    layout = table.get("layout", LAYOUTS[0])
    if layout not in LAYOUTS:
        raise InputError(f"{where}.layout must be one of {', '.join(LAYOUTS)}, got {shown(repr(layout))}")
    return LogSettings(dbc=None if dbc is None else path.parent / dbc, rate=None if rate is None else float(rate), layout=layout)


def _column_spec(where: str, signal: str, table) -> ColumnSpec:
    """One ``[columns.<signal>]`` table, validated; ``where`` starts every error message."""
    if signal not in _KINDS:
        raise InputError(f"{where}: unknown signal '{shown(signal)}' (known: {', '.join(LOG_REQUIRED + LOG_OPTIONAL)})")
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table with at least 'name'")
    unknown = first_unknown(table, _SPEC_KEYS)
    if unknown is not None:
        raise InputError(f"{where}: unknown key '{shown(unknown)}'")
    synthesize = table.get("synthesize")
    if synthesize is not None:
        if not signal.startswith("omega_") or synthesize != SYNTHESIZE_FREE_ROLLING:
            raise InputError(f"{where}: synthesize = \"{SYNTHESIZE_FREE_ROLLING}\" is available for wheel speeds only")
        if "name" in table:
            raise InputError(f"{where}: give either 'name' or 'synthesize', not both")
        return ColumnSpec(name=None, synthesize=synthesize)
    name = table.get("name")
    if not isinstance(name, str) or not name:
        raise InputError(f"{where}: 'name' must be the source column name")
    unit = table.get("unit")
    if unit is not None:
        if unit not in UNITS:
            raise InputError(f"{where}: unknown unit '{shown(unit)}' (known: {', '.join(UNITS)})")
        if UNITS[unit][0] not in _KINDS[signal]:
            raise InputError(f"{where}: unit '{unit}' is a {UNITS[unit][0]}, not a {' or '.join(_KINDS[signal])}")
    sign = table.get("sign", 1)
    if sign not in (1, -1) or isinstance(sign, bool):
        raise InputError(f"{where}: sign must be 1 or -1, got {shown(repr(sign))}")
    scale = table.get("scale", 1.0)
    if not is_number(scale) or not SCALE_LIMITS[0] <= abs(scale) <= SCALE_LIMITS[1]:
        raise InputError(f"{where}: scale must be a number of magnitude {SCALE_LIMITS[0]:g} to {SCALE_LIMITS[1]:g}, got {scale!r}")
    ratio = table.get("steering_ratio")
    if ratio is not None:
        if signal != "steer":
            raise InputError(f"{where}: steering_ratio applies to steer only")
        if not is_number(ratio) or ratio <= 0:
            raise InputError(f"{where}: steering_ratio must be a positive number, got {ratio!r}")
    delay = table.get("delay", 0.0)
    if not is_number(delay) or abs(delay) > DELAY_LIMIT:
        raise InputError(f"{where}: delay must be a number of seconds within +-{DELAY_LIMIT:g}, got {shown(repr(delay))}")
    method = table.get("method", ALIGN_METHODS[0])
    if method not in ALIGN_METHODS:
        raise InputError(f"{where}: method must be one of {', '.join(ALIGN_METHODS)}, got {shown(repr(method))}")
    return ColumnSpec(
        name=name, unit=unit, sign=float(sign), scale=float(scale), steering_ratio=None if ratio is None else float(ratio), delay=float(delay), method=method,
    )
