"""Where the pipeline's logs come from: a log file read into vestim's schema and completed with the vehicle.

:func:`vestim.io.logs.read_log` reads and converts a file but knows no physics; the wheel
speeds a column map synthesizes (``synthesize = "free-rolling"``) need the vehicle model,
so :func:`load_log` computes them here with
:func:`vestim.physics.free_rolling.free_rolling_wheel_speed` and then checks the complete log.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from vestim.errors import InputError
from vestim.io.columns import ColumnMap
from vestim.io.logs import Log, check_log, read_log
from vestim.layout import WHEELS
from vestim.physics.free_rolling import free_rolling_wheel_speed


def load_log(path: str | Path, columns: ColumnMap | None = None, vehicle=None) -> Log:
    """Read a log file into our schema, with its synthesized wheel speeds; checked.

    Parameters
    ----------
    path : path
        The log (CSV, Parquet, MF4/MDF, or a folder of signal files).
    columns : ColumnMap, optional
        How our signals are named and scaled in the file (default: our own names, SI).
    vehicle : Vehicle, optional
        The source of the wheel radius (wheel speeds given as circumferential speed) and of
        the geometry of synthesized wheel speeds; needed only for those.
    """
    log = read_log(path, columns, wheel_radius=None if vehicle is None else vehicle.wheel_radius)
    if not log.synthesize:
        return log  # complete: read_log has checked it
    log = _synthesize(log, columns, vehicle)
    check_log(log)
    return log


def _synthesize(log: Log, columns: ColumnMap, vehicle) -> Log:
    """The log with its free-rolling wheel speeds (from the reference vx and the measured yaw rate)."""
    if vehicle is None:
        raise InputError(f"{columns.source}: synthesized wheel speeds need the vehicle")
    if "vx" not in log.columns:
        raise InputError(f"{log.source}: synthesized wheel speeds need a reference 'vx' column")
    vx, yaw_rate, steer = (log.columns[name] for name in ("vx", "yaw_rate", "steer"))
    synthesized = {signal: free_rolling_wheel_speed(vehicle, WHEELS.index(signal.removeprefix("omega_")), vx, yaw_rate, steer) for signal in log.synthesize}
    return replace(log, columns={**log.columns, **synthesized}, synthesize=())
