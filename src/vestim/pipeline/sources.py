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
from vestim.physics.mounting import acceleration_at_cg, yaw_acceleration


def load_log(path: str | Path, columns: ColumnMap | None = None, vehicle=None, imu=None) -> Log:
    """Read a log file into our schema, with its synthesized wheel speeds and its accelerations at the CG; checked.

    Parameters
    ----------
    path : path
        The log (CSV, Parquet, MF4/MDF, or a folder of signal files).
    columns : ColumnMap, optional
        How our signals are named and scaled in the file (default: our own names, SI).
    vehicle : Vehicle, optional
        The source of the wheel radius (wheel speeds given as circumferential speed) and of
        the geometry of synthesized wheel speeds; needed only for those.
    imu : ImuMounting, optional
        Where the log's accelerometers sit (a vehicle file's ``[imu]``): ax, ay are moved to
        the CG (:func:`vestim.physics.mounting.acceleration_at_cg`).  None: measured at the CG.
    """
    log = read_log(path, columns, wheel_radius=None if vehicle is None else vehicle.wheel_radius)
    if log.synthesize:
        log = _synthesize(log, columns, vehicle)
        check_log(log)
    return log if imu is None or (imu.x == 0.0 and imu.y == 0.0) else _at_cg(log, imu)


def _at_cg(log: Log, imu) -> Log:
    """The log with its ax, ay moved from the accelerometers' mounting to the CG."""
    yaw_rate = log.columns["yaw_rate"]
    ax, ay = acceleration_at_cg(log.columns["ax"], log.columns["ay"], yaw_rate, yaw_acceleration(log.columns["t"], yaw_rate), imu.x, imu.y)
    return replace(log, columns={**log.columns, "ax": ax, "ay": ay})


def _synthesize(log: Log, columns: ColumnMap, vehicle) -> Log:
    """The log with its free-rolling wheel speeds (from the reference vx and the measured yaw rate)."""
    if vehicle is None:
        raise InputError(f"{columns.source}: synthesized wheel speeds need the vehicle")
    if "vx" not in log.columns:
        raise InputError(f"{log.source}: synthesized wheel speeds need a reference 'vx' column")
    vx, yaw_rate, steer = (log.columns[name] for name in ("vx", "yaw_rate", "steer"))
    synthesized = {signal: free_rolling_wheel_speed(vehicle, WHEELS.index(signal.removeprefix("omega_")), vx, yaw_rate, steer) for signal in log.synthesize}
    return replace(log, columns={**log.columns, **synthesized}, synthesize=())
