"""What every job shares: where outputs go, the vehicle file and the observer gains it gives."""

from __future__ import annotations

import contextlib
import math
import warnings
from pathlib import Path

from vestim.errors import InputError, VestimWarning, shown
from vestim.estimators.friction import adaptation_for
from vestim.estimators.offsets import OFFSET_MODES, OFFSETS_OFF
from vestim.physics.offsets import DEFAULT_OFFSETS
from vestim.physics.params import VehicleFile, default_vehicle_file, load_vehicle_file

#: Default parent folder of the jobs' output folders.
RUNS_DIR = Path("runs")


def vehicle_file_or_default(vehicle_path: Path | None) -> VehicleFile:
    """The vehicle file at ``vehicle_path``, or the default vehicle's."""
    return default_vehicle_file() if vehicle_path is None else load_vehicle_file(vehicle_path)


def scenario_vehicle_file(vehicle_path: Path | None) -> VehicleFile:
    """:func:`vehicle_file_or_default` for a simulated drive: a ``[prefilter]`` (for logs) gets a one-line warning that the simulated sensors are used as they come."""
    vehicle_file = vehicle_file_or_default(vehicle_path)
    if vehicle_file.prefilter is not None:
        warnings.warn(f"{vehicle_file.source}: the [prefilter] table applies to logs; the scenario's simulated sensors are used as they come", VestimWarning, stacklevel=3)
    return vehicle_file


def vehicle_and_gains(scenario, vehicle_path: Path | None):
    """The truth's vehicle file (:func:`scenario_vehicle_file`) and the observer gains: the file's ``[observer]`` if it has one, else the scenario's."""
    vehicle_file = scenario_vehicle_file(vehicle_path)
    gains = vehicle_file.gains if vehicle_path is not None and vehicle_file.gains is not None else scenario.gains
    return vehicle_file, gains


def json_safe(value):
    """``value`` (metrics: nested dicts, lists, numbers) with every non-finite number as None (JSON's null): a diverged estimate's errors, said honestly."""
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _file_states(folder: Path) -> dict:
    """Each file directly in ``folder``: what tells a rewritten file (inode, size, modification time)."""
    if not folder.is_dir():
        return {}
    return {entry.name: (entry.stat().st_ino, entry.stat().st_size, entry.stat().st_mtime_ns) for entry in folder.iterdir() if entry.is_file()}


@contextlib.contextmanager
def output_set(folder: Path):
    """Write a job's output set (its files, then its manifest by :func:`record_output`) inside this context: all of it, or none of it.

    On entering, the folder's manifest goes: it would label files about to be replaced.  An
    exception inside removes every file of the folder written since (each file is written
    atomically, so the folder holds no partial file either) and is raised again.
    """
    from vestim.io.manifest import MANIFEST_NAME

    folder = Path(folder)
    (folder / MANIFEST_NAME).unlink(missing_ok=True)
    before = _file_states(folder)
    try:
        yield folder
    except BaseException:
        for name, state in _file_states(folder).items():
            if before.get(name) != state:
                (folder / name).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def recorded_warnings():
    """The :class:`~vestim.errors.VestimWarning` lines said inside the block, as a list (for the manifest).

    Every warning is said again as the block ends (to the CLI's stderr, or to whoever records
    them around it), in its order; an exception inside the block goes out with them said first.
    """
    said = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", VestimWarning)
        try:
            yield said
        finally:
            said.extend(shown(str(item.message).strip()) for item in caught if issubclass(item.category, VestimWarning))
    for item in caught:
        warnings.warn_explicit(item.message, item.category, item.filename, item.lineno)


def record_output(output: Path, job: str, files: dict, vehicle_file: VehicleFile | None, gains=None, settings: dict | None = None,
                  metrics: dict | None = None, command: str | None = None, report: bool = False) -> str:  # fmt: skip
    """Write ``output``'s manifest (always: `vestim report` reads it later) and, with ``report``, its HTML report.

    ``output`` is the job's folder (the estimate file for `vestim estimate`); ``files`` maps
    roles to the file names written there; ``settings`` are the job's settings (JSON values,
    paths as text).  Returns the line to add to the job's summary ("" without a report).
    """
    from dataclasses import replace

    from vestim.physics.vehicle_writer import vehicle_file_to_toml
    from vestim.io.manifest import Manifest, write_manifest

    manifest = Manifest(
        job=job, files=files, command=command,
        vehicle_source=None if vehicle_file is None else vehicle_file.source,
        vehicle_toml=None if vehicle_file is None else vehicle_file_to_toml(replace(vehicle_file, gains=gains)),
        settings={key: (str(value) if isinstance(value, Path) else value) for key, value in (settings or {}).items()},
        metrics=metrics,
    )  # fmt: skip
    write_manifest(output, manifest)
    if not report:
        return ""
    from vestim.report import write_report

    return f"\nreport in {write_report(output)}"


def friction_choice(friction: str | None, scenario, vehicle_file, estimator):
    """``(mode, adaptation)``: ``--friction`` or the scenario's default, and the settings to estimate with (None for ``known``)."""
    mode = scenario.friction if friction is None else friction
    adaptation = adaptation_for(mode, vehicle_file.friction)
    if adaptation is not None:
        estimator.check_adapts()
    return mode, adaptation


def offset_tracking(mode: str, vehicle_file):
    """The OffsetTracking ``--offsets`` asks for: None for ``off``, the file's ``[offsets]`` (or the defaults) for ``estimate``."""
    if mode not in OFFSET_MODES:
        raise InputError(f"offsets must be one of {', '.join(OFFSET_MODES)}, got {mode!r}")
    return None if mode == OFFSETS_OFF else (vehicle_file.offsets or DEFAULT_OFFSETS)


def offsets_summary(offsets, lead: str = "; sensor offsets at the end: ") -> str:
    """``""`` without estimated offsets (None), else ``lead`` and the offsets removed at the end of a drive (``offsets``: (n, 4))."""
    if offsets is None:
        return ""
    ax, ay, yaw_rate, steer = offsets[-1]
    return f"{lead}ax {ax:.3g} m/s^2, ay {ay:.3g} m/s^2, yaw rate {yaw_rate:.3g} rad/s, steer {steer:.3g} rad"
