"""Where the pipeline's logs come from: a log file read into vestim's schema and completed with the vehicle.

:func:`vestim.io.logs.read_log` reads and converts a file but knows no physics; the wheel
speeds a column map synthesizes (``synthesize = "free-rolling"``) need the vehicle model,
so :func:`load_log` computes them here with
:func:`vestim.physics.free_rolling.free_rolling_wheel_speed` and then checks the complete log.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from vestim.errors import InputError, shown
from vestim.io.columns import ColumnMap
from vestim.io.logs import PART_SAMPLES, Log, check_log, iter_log, read_log
from vestim.layout import WHEELS
from vestim.physics.free_rolling import free_rolling_wheel_speed
from vestim.physics.prefilter import PREFILTER_CHANNELS, PrefilterRun, sample_rate
from vestim.physics.mounting import YAW_ACCELERATION_WINDOW, acceleration_at_cg, imu_to_body, yaw_acceleration

#: Neighbouring samples the yaw-acceleration fit of a part reads on each side, in fit windows (it needs half of one).
MOUNTING_MARGIN_WINDOWS = 2


def load_log(path: str | Path, columns: ColumnMap | None = None, vehicle=None, imu=None, prefilter=None, speed_radius: float | None = None) -> Log:
    """Read a log file into our schema, with its synthesized wheel speeds, its accelerations at the CG, prefiltered; checked.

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
        Where the log's IMU sits and how it is turned (a vehicle file's ``[imu]``): ax, ay and
        the yaw rate are turned into the body's axes, gravity taken out
        (:func:`vestim.physics.mounting.imu_to_body`), and ax, ay moved to the CG
        (:func:`vestim.physics.mounting.acceleration_at_cg`).  None: measured at the CG, in the body's axes.
    prefilter : Prefilter, optional
        A vehicle file's ``[prefilter]``: ax, ay and the yaw rate low-passed (after the move to
        the CG; :func:`prefiltered_log`).  None: used as they come.
    speed_radius : float, optional
        [m] What wheel speeds given as circumferential speeds are divided by (a vehicle file's
        :attr:`~vestim.physics.params.VehicleFile.speed_radius`); default the vehicle's ``wheel_radius``.
    """
    log = read_log(path, columns, wheel_radius=_speed_radius(vehicle, speed_radius))
    if log.synthesize:
        log = _synthesize(log, columns, vehicle)
        check_log(log)
    if _moves(imu):
        log = _part_by_part(log, lambda parts: _moved_to_cg(parts, imu), ("ax", "ay", "yaw_rate"))
    return prefiltered_log(log, prefilter)


def prefiltered_log(log: Log, prefilter) -> Log:
    """``log`` with ax, ay and the yaw rate through ``prefilter`` (a :class:`~vestim.physics.prefilter.Prefilter`; None: ``log`` itself).

    Part by part, as :func:`log_parts` filters a log read in parts: the same values.
    """
    return log if prefilter is None else _part_by_part(log, lambda parts: _prefiltered(parts, prefilter), PREFILTER_CHANNELS)


def _part_by_part(log: Log, transform, names) -> Log:
    """``log`` with the columns ``names`` as ``transform`` (a pass over parts, as :func:`log_parts` makes one) gives them on its parts: the same values."""
    parts = list(transform(cut_log(log)))
    return replace(log, columns={**log.columns, **{name: np.concatenate([part.columns[name] for part in parts]) for name in names if name in log.columns}})


def _moves(imu) -> bool:
    """Whether an ``[imu]`` mounting changes the signals (None, or at the CG in the body's axes: no)."""
    return imu is not None and (imu.x != 0.0 or imu.y != 0.0 or imu.turned)


def _speed_radius(vehicle, speed_radius: float | None) -> float | None:
    return speed_radius if speed_radius is not None else (None if vehicle is None else vehicle.wheel_radius)


def log_parts(path: str | Path, columns: ColumnMap | None = None, vehicle=None, imu=None, rows: int | None = None, prefilter=None,
              speed_radius: float | None = None) -> Iterator[Log]:  # fmt: skip
    """:func:`load_log`'s log a part of ``rows`` samples (default :data:`PART_SAMPLES`) at a time (:func:`vestim.io.logs.iter_log`), completed as there.

    The synthesized wheel speeds are computed part by part (they are pointwise); the
    accelerations are moved to the CG with the neighbouring parts' samples at the edges, so the
    parts are the whole log's, cut.  The parts are not checked (:func:`vestim.pipeline.log_stream.scan_log` does).
    """
    rows = PART_SAMPLES if rows is None else rows
    parts = iter_log(path, columns, wheel_radius=_speed_radius(vehicle, speed_radius), rows=rows)
    parts = (_synthesize(part, columns, vehicle) if part.synthesize else part for part in parts)
    parts = _moved_to_cg(parts, imu) if _moves(imu) else parts
    yield from (parts if prefilter is None else _prefiltered(parts, prefilter))


def _prefiltered(parts: Iterator[Log], prefilter) -> Iterator[Log]:
    """Parts with ax, ay and the yaw rate low-passed, the filter's state carried from part to part (:class:`~vestim.physics.prefilter.PrefilterRun`).

    The filter is designed at the first part's sample rate (:func:`vestim.physics.prefilter.sample_rate`).
    A first part whose time gives no rate is passed on unfiltered: the scan refuses the log there.
    """
    run = None
    for part in parts:
        t = part.columns["t"]
        if run is None:
            rate = sample_rate(t)
            if not np.isfinite(rate):
                yield part
                continue
            run = PrefilterRun(prefilter, rate, part.source)
        yield replace(part, columns={**part.columns, **run.apply(t, part.columns, part.source, part.first_row)})


def _moved_to_cg(parts: Iterator[Log], imu) -> Iterator[Log]:
    """Parts with their ax, ay, yaw rate in the body's axes (:func:`_in_body_axes`) and ax, ay moved to the CG, each with its neighbours at hand (:func:`_part_at_cg`)."""
    parts = (_in_body_axes(part, imu) for part in parts) if imu.turned else parts
    previous, current = None, next(parts, None)
    while current is not None:
        following = next(parts, None)
        yield _part_at_cg(previous, current, following, imu)
        previous, current = current, following


def _in_body_axes(part: Log, imu) -> Log:
    """A part's ax, ay, yaw rate turned from the IMU's axes into the body's, gravity taken out (pointwise)."""
    ax, ay, yaw_rate = imu_to_body(part.columns["ax"], part.columns["ay"], part.columns["yaw_rate"], imu.roll, imu.pitch, imu.yaw)
    return replace(part, columns={**part.columns, "ax": ax, "ay": ay, "yaw_rate": yaw_rate})


def cut_log(log: Log, rows: int | None = None) -> Iterator[Log]:
    """An in-memory log as consecutive parts of ``rows`` samples (views; default :data:`PART_SAMPLES`), for a pass that takes parts."""
    rows, count = PART_SAMPLES if rows is None else rows, len(log)
    for start in range(0, max(count, 1), rows):
        yield replace(log, columns={name: values[start : start + rows] for name, values in log.columns.items()}, first_row=log.first_row + start)


def _part_at_cg(previous: Log | None, current: Log, following: Log | None, imu) -> Log:
    """A part's ax, ay moved to the CG, its yaw acceleration fitted over its neighbours' edge samples too.

    A part whose time is not finite and increasing is left as it is: the scan refuses it.
    The margin is :data:`MOUNTING_MARGIN_WINDOWS` fit windows at the median step of the part
    (with the part before for a part of one sample).
    """
    t = current.columns["t"]
    near = t if t.size > 1 or previous is None else np.concatenate([previous.columns["t"][-1:], t])
    steps = np.diff(near)
    if not np.all(np.isfinite(t)) or steps.size == 0 or not np.all(steps > 0):
        return current
    if imu.x == 0.0 and imu.y == 0.0:
        return current
    margin = MOUNTING_MARGIN_WINDOWS * int(round(YAW_ACCELERATION_WINDOW / float(np.median(steps)))) + 2
    before = {} if previous is None else {name: previous.columns[name][-margin:] for name in ("t", "yaw_rate")}
    after = {} if following is None else {name: following.columns[name][:margin] for name in ("t", "yaw_rate")}
    joined = {name: np.concatenate([side[name] for side in (before, current.columns, after) if side]) for name in ("t", "yaw_rate")}
    start = before["t"].size if before else 0
    if not np.all(np.diff(joined["t"]) > 0):  # a neighbour's time is not finite or increasing: the scan refuses the log there
        joined, start = {name: current.columns[name] for name in ("t", "yaw_rate")}, 0
    alpha = yaw_acceleration(joined["t"], joined["yaw_rate"])[start : start + t.size]
    ax, ay = acceleration_at_cg(current.columns["ax"], current.columns["ay"], current.columns["yaw_rate"], alpha, imu.x, imu.y)
    return replace(current, columns={**current.columns, "ax": ax, "ay": ay})


def _synthesize(log: Log, columns: ColumnMap, vehicle) -> Log:
    """The log with its free-rolling wheel speeds (from the reference vx and the measured yaw rate)."""
    if vehicle is None:
        raise InputError(f"{shown(columns.source)}: synthesized wheel speeds need the vehicle")
    if "vx" not in log.columns:
        raise InputError(f"{shown(log.source)}: synthesized wheel speeds need a reference 'vx' column")
    vx, yaw_rate, steer = (log.columns[name] for name in ("vx", "yaw_rate", "steer"))
    synthesized = {signal: free_rolling_wheel_speed(vehicle, WHEELS.index(signal.removeprefix("omega_")), vx, yaw_rate, steer) for signal in log.synthesize}
    return replace(log, columns={**log.columns, **synthesized}, synthesize=())
