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
_SPEC_KEYS = {"name", "unit", "sign", "scale", "steering_ratio", "synthesize"}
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
    columns = single_table(read_toml(path, "column map"), path, "columns", "[columns.<signal>] tables")
    specs = {signal: _column_spec(f"{shown(path)}: columns.{shown(signal)}", signal, table) for signal, table in columns.items()}
    return ColumnMap(specs=specs, source=str(path))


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
    return ColumnSpec(name=name, unit=unit, sign=float(sign), scale=float(scale), steering_ratio=None if ratio is None else float(ratio))
