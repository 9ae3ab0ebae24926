"""`vestim estimate` on a fleet of logs: folders and globs, spread over dask.distributed workers.

Every log is estimated as `vestim estimate` estimates one (:func:`vestim.jobs.logs.estimate_log_file`)
into ``OUT/<the log's relative path, stem>_estimate.parquet`` with its manifest beside it;
``fleet.parquet`` and ``fleet.md`` summarise the fleet, one row per log: its duration, samples,
status counts, errors against its reference where it has one, or the one-line error of a log
that failed.  A failed log is recorded and the others go on.  ``resume`` skips the logs whose
estimate and manifest are already there (the manifest is written last).  Each log is
estimated alone, so the numbers are the same on any number of workers or a separate scheduler.
"""

from __future__ import annotations

import glob
import json
import re
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vestim.errors import InputError, VestimError, VestimWarning, shown
from vestim.estimators.offsets import OFFSETS_OFF
from vestim.estimators.safety_net import SAFETY_NET_DEFAULT
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.io.files import write_table, write_text
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.io.manifest import JOB_FLEET
from vestim.io.readers import LOG_SUFFIXES, SIGNAL_SUFFIX
from vestim.pipeline.outputs import place_inside

#: The fleet's summary files in the output folder.
FLEET_TABLE, FLEET_MARKDOWN = "fleet.parquet", "fleet.md"
#: Suffix of each log's estimate in the output folder.
ESTIMATE_SUFFIX = "_estimate.parquet"
FLEET_COLUMNS = (
    "log", "status", "error", "estimate", "samples", "duration_s", "flagged_samples", "status_counts",
    "rmse_vx", "rmse_vy", "rmse_beta", "max_abs_vx", "max_abs_vy", "max_abs_beta", "warnings",
)  # fmt: skip
"""The columns of fleet.parquet, in order."""
#: The error columns of fleet.parquet (NaN where a log has no reference, or failed).
ERROR_COLUMNS = ("rmse_vx", "rmse_vy", "rmse_beta", "max_abs_vx", "max_abs_vy", "max_abs_beta")
#: Default output folder of a fleet.
FLEET_DIR = Path("runs") / "fleet"


@dataclass(frozen=True)
class FleetLog:
    """One log of a fleet: where it is, and its path relative to what was asked for (its place under OUT)."""

    path: Path
    relative: Path


def is_signal_folder(path: Path) -> bool:
    """True for a folder that is one log: it holds .txt signal files and no log file."""
    entries = [entry for entry in path.iterdir() if entry.is_file()]
    return any(e.suffix.lower() == SIGNAL_SUFFIX for e in entries) and not any(e.suffix.lower() in LOG_SUFFIXES for e in entries)


def _is_log_file(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in LOG_SUFFIXES and not path.name.startswith(".") and not path.stem.endswith("_estimate")


def _is_output(path: Path, output_folders: set) -> bool:
    """True for a file vestim wrote: inside an output folder (one with a manifest), or an estimate with its manifest beside it."""
    from vestim.io.manifest import MANIFEST_SUFFIX

    return any(folder in path.parents for folder in output_folders) or path.with_name(path.stem + MANIFEST_SUFFIX).exists()


def _in_folder(folder: Path, exclude: Path | None) -> list[FleetLog]:
    from vestim.io.manifest import MANIFEST_NAME

    try:
        outputs = {manifest.parent for manifest in folder.rglob(MANIFEST_NAME)}
        found = sorted(
            p for p in folder.rglob("*")
            if _is_log_file(p) and not _is_output(p, outputs) and (exclude is None or exclude not in p.resolve().parents)
        )  # fmt: skip
    except OSError as error:
        raise InputError(f"{folder}: cannot read the folder ({error.strerror or error})") from None
    if not found:
        raise InputError(f"{folder}: no logs in the folder (CSV, Parquet, MF4/MDF, searched in its subfolders)")
    return [FleetLog(path, path.relative_to(folder)) for path in found]


def _glob_base(pattern: str) -> Path:
    """The part of a glob pattern before its first wildcard: what the matches are relative to."""
    parts = Path(pattern).parts
    fixed = [part for part in parts[: next((i for i, part in enumerate(parts) if glob.has_magic(part)), len(parts))]]
    return Path(*fixed) if fixed else Path(".")


def find_logs(arguments, exclude: Path | None = None) -> tuple[list[FleetLog], bool]:
    """The logs that ``arguments`` (files, folders, glob patterns) name, and whether they make a fleet.

    A fleet is more than one log, a glob, or a folder of logs; one log file (or one
    signal folder) alone is not.  ``exclude``: a folder whose files are never logs (the output).
    """
    logs, fleet = [], len(arguments) > 1
    exclude = None if exclude is None else Path(exclude).resolve()
    for argument in arguments:
        argument = str(argument)
        path = Path(argument)
        if glob.has_magic(argument) and not path.exists():
            fleet = True
            base = _glob_base(argument)
            matches = [Path(match) for match in sorted(glob.glob(argument, recursive=True))]
            matches = [m for m in matches if _is_log_file(m) or (m.is_dir() and is_signal_folder(m))]
            if not matches:
                raise InputError(f"no log matches '{argument}'")
            logs += [FleetLog(match, place_inside(match.relative_to(base))) for match in matches]  # a '..' of the pattern never leads out of --out
        elif path.is_dir() and not is_signal_folder(path):
            fleet = True
            logs += _in_folder(path, exclude)
        elif path.exists():
            logs.append(FleetLog(path, Path(path.name)))
        else:
            raise InputError(f"{argument}: log file not found")
    unique, seen, places = [], set(), {}
    for log in logs:
        key = log.path.resolve()
        if key in seen:
            continue
        seen.add(key)
        place = log.relative.with_suffix("")
        if place in places:
            raise InputError(f"{log.path} and {places[place]} would both be written to {place}{ESTIMATE_SUFFIX}: give them from their common folder")
        places[place] = log.path
        unique.append(log)
    return unique, fleet


def estimate_path(out_dir: Path, log: FleetLog) -> Path:
    """Where the estimate of ``log`` goes under ``out_dir``."""
    relative = log.relative
    name = relative.name if log.path.is_dir() else relative.stem
    return Path(out_dir) / relative.parent / f"{name}{ESTIMATE_SUFFIX}"


def _row(log: FleetLog, out_dir: Path, record=None, error: str | None = None) -> dict:
    row = dict.fromkeys(FLEET_COLUMNS)
    row.update(log=log.relative.as_posix(), status="ok" if error is None else "failed", error=error or "", warnings="", estimate=estimate_path(out_dir, log).relative_to(out_dir).as_posix())
    if record is None:
        row.update(samples=0, duration_s=np.nan, flagged_samples=0, status_counts="{}")
    else:
        counts = record["status_counts"]
        row.update(samples=record["samples"], duration_s=record["duration"], flagged_samples=record["samples"] - counts.get("ok", 0), status_counts=json.dumps(counts, sort_keys=True))
        metrics = record["metrics"] or {}
        for kind, key in (("rmse", "rmse"), ("max_abs", "max_abs_error")):
            for state in ("vx", "vy", "beta"):
                value = metrics.get(key, {}).get(state)
                row[f"{kind}_{state}"] = np.nan if value is None else float(value)
    for column in ERROR_COLUMNS:
        row[column] = np.nan if row[column] is None else row[column]
    return row


def _estimate_one(log: FleetLog, out_dir: Path, vehicle_path: Path, settings: dict) -> dict:
    """One log, in a worker: the fleet row (a failure is a row with its error, never an exception)."""
    from vestim.jobs.logs import estimate_log_file
    from vestim.physics.params import load_vehicle_file

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", VestimWarning)
            record = estimate_log_file(log.path, load_vehicle_file(vehicle_path), estimate_path(out_dir, log), **settings)
        row = _row(log, out_dir, {"samples": record.samples, "duration": record.duration, "status_counts": record.status_counts, "metrics": record.metrics})
        row["warnings"] = "; ".join(str(warning.message) for warning in caught if issubclass(warning.category, VestimWarning))
        return row
    except VestimError as error:
        return _row(log, out_dir, error=str(error))
    except Exception as error:  # an unexpected failure of one log must not stop the fleet: recorded with its type
        text = str(error).splitlines()[0] if str(error) else ""
        return _row(log, out_dir, error=f"{type(error).__name__}: {text}")


def _finished_row(future, log: FleetLog, out_dir: Path) -> dict:
    """The fleet row a finished dask ``future`` of ``log`` gives: its result, or a failed row when its worker died.

    :func:`_estimate_one` never raises, so an exception here is the worker's: killed (out
    of memory, a signal) as often as dask retries a task, or lost with its scheduler.
    """
    try:
        return future.result()
    except Exception as error:  # noqa: BLE001 - one log's lost worker must not stop the fleet
        text = str(error).splitlines()[0] if str(error) else ""
        return _row(log, out_dir, error=f"its worker died while estimating it ({type(error).__name__}: {shown(text)})")


def _earlier_warnings(out_dir: Path) -> dict:
    """Log -> the warnings the fleet table in ``out_dir`` holds for it ({} without a readable table): what a resumed log warned when it was estimated."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(Path(out_dir) / FLEET_TABLE, columns=["log", "warnings"]).to_pydict()
    except (OSError, ValueError, KeyError, TypeError):  # absent, damaged or not a fleet table: nothing known
        return {}
    return {log: text for log, text in zip(table["log"], table["warnings"]) if isinstance(log, str) and isinstance(text, str)}


def _existing(log: FleetLog, out_dir: Path, warned: str = "") -> dict | None:
    """The row of a log already estimated (its estimate and manifest there), for ``resume``, with the warnings it gave (``warned``); None if it is not."""
    import pyarrow.parquet as pq

    from vestim.io.manifest import read_manifest
    from vestim.pipeline.log_stream import status_counts

    path = estimate_path(out_dir, log)
    try:
        manifest, _ = read_manifest(path)
        table = pq.read_table(path, columns=["t", "status"]).to_pandas()
    except (VestimError, OSError, ValueError):
        return None
    t = table["t"].to_numpy()
    row = _row(log, out_dir, {"samples": int(t.size), "duration": float(t[-1] - t[0]), "status_counts": status_counts(table["status"]), "metrics": manifest.metrics})
    row["warnings"] = warned
    return row


#: The settings of :func:`~vestim.jobs.logs.estimate_log_file` that make a log's estimate what it is (``report`` only adds a file).
ESTIMATE_SETTINGS = ("initial", "max_missing", "observer", "checks", "friction", "offsets", "safety_net", "max_beta_std")


def resume_settings(vehicle_path: Path, settings: dict) -> dict:
    """What a fleet's estimates are made with, as ``--resume`` compares them: the vehicle and column map by content, the sensor model by value, the rest as given."""
    from vestim.analysis.cluster import digest, file_digest

    sensors = settings.get("sensors")
    recorded = {"vehicle": file_digest(vehicle_path), "columns": file_digest(settings.get("columns_path")), "sensors": None if sensors is None else digest(sensors)}
    recorded.update({key: settings.get(key) for key in ESTIMATE_SETTINGS})
    return recorded


@dataclass(frozen=True)
class FleetResult:
    """A fleet's outcome: its summary table (one row per log), how many logs were estimated now, the wall time."""

    table: object  # pandas.DataFrame, FLEET_COLUMNS, one row per log in the order given
    computed: int  # logs estimated now (the others were already there)
    wall_time: float  # s

    @property
    def failed(self) -> int:
        return int((self.table["status"] != "ok").sum())


def estimate_fleet(logs: list[FleetLog], vehicle_path: Path, out_dir: Path, settings: dict, workers: int = 2, scheduler: str | None = None,
                   resume: bool = False, progress=None) -> FleetResult:  # fmt: skip
    """Estimate every log on dask (``settings``: :func:`~vestim.jobs.logs.estimate_log_file`'s keyword arguments); write fleet.parquet and fleet.md."""
    import pandas as pd
    from dask.distributed import as_completed

    from vestim.analysis.cluster import check_resume_settings, check_workers, dask_client, record_resume_settings
    from vestim.physics.params import load_vehicle_file

    load_vehicle_file(vehicle_path)  # a bad vehicle file is one error, not one per log
    check_workers(workers, scheduler)
    started = time.perf_counter()
    out_dir = Path(out_dir)
    recorded = resume_settings(vehicle_path, settings)
    check_resume_settings(out_dir, recorded, resume)
    earlier = _earlier_warnings(out_dir) if resume else {}
    rows = {index: _existing(log, out_dir, earlier.get(log.relative.as_posix(), "")) for index, log in enumerate(logs)} if resume else {}
    todo = [index for index, log in enumerate(logs) if rows.get(index) is None]
    if progress is not None:
        progress(len(logs) - len(todo), len(logs))
    if todo:
        client, cluster = dask_client(workers, scheduler)
        try:
            record_resume_settings(out_dir, recorded)  # once the workers are there: an unreachable scheduler leaves nothing
            futures = {client.submit(_estimate_one, logs[index], out_dir, Path(vehicle_path), settings, pure=False): index for index in todo}
            for done, future in enumerate(as_completed(futures), start=len(logs) - len(todo) + 1):
                rows[futures[future]] = _finished_row(future, logs[futures[future]], out_dir)
                if progress is not None:
                    progress(done, len(logs))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    table = pd.DataFrame([rows[index] for index in range(len(logs))], columns=list(FLEET_COLUMNS))
    if not todo:
        record_resume_settings(out_dir, recorded)
    write_table(out_dir / FLEET_TABLE, table)
    write_text(out_dir / FLEET_MARKDOWN, fleet_markdown(table))
    return FleetResult(table=table, computed=len(todo), wall_time=time.perf_counter() - started)


#: The cell separator, escaped as GitHub's tables read it (inside a code span too).
MARKDOWN_PIPE_ESCAPE = "\\|"
#: A backtick in a cell of plain text, escaped (it would open a code span).
MARKDOWN_BACKTICK_ESCAPE = "\\`"


def markdown_cell(text, code: bool = False) -> str:
    """``text`` (a log's name, an error: any user text) as one cell of a Markdown table row.

    Control characters are escaped (:func:`vestim.errors.shown`: a newline becomes ``\\n``,
    so the row stays one line) and ``|`` is escaped.  ``code``: the text as a code span, its
    fence one backtick longer than the longest run of backticks in it; else backticks are escaped.
    """
    cell = shown(text).replace("|", MARKDOWN_PIPE_ESCAPE)
    if not code:
        return cell.replace("`", MARKDOWN_BACKTICK_ESCAPE)
    fence = "`" * (max((len(run) for run in re.findall("`+", cell)), default=0) + 1)
    padding = " " if cell.startswith("`") or cell.endswith("`") else ""
    return f"{fence}{padding}{cell}{padding}{fence}"


def fleet_markdown(table) -> str:
    """fleet.md: the totals, then one line per log."""
    ok = table[table["status"] == "ok"]
    hours = float(np.nansum(ok["duration_s"])) / 3600.0
    lines = [
        f"# Fleet: {len(table)} logs, {len(ok)} estimated, {len(table) - len(ok)} failed; {hours:.2f} h, {int(ok['samples'].sum())} samples",
        "",
        "| log | status | samples | duration [s] | flagged | vx RMSE | vy RMSE | beta RMSE | error |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in table.itertuples(index=False):
        cells = [markdown_cell(row.log, code=True), row.status, str(row.samples), "" if not np.isfinite(row.duration_s) else f"{row.duration_s:.1f}", str(row.flagged_samples)]
        cells += ["" if not np.isfinite(value) else f"{value:.4g}" for value in (row.rmse_vx, row.rmse_vy, row.rmse_beta)]
        cells.append(markdown_cell(row.error or (f"warning: {row.warnings}" if row.warnings else "")))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def fleet_and_write(logs: list[FleetLog], vehicle_path: Path, out_dir: Path = FLEET_DIR, columns_path: Path | None = None, initial=None,
                    max_missing: float | None = None, observer: str = SMO_NAME, sensors=None, workers: int = 2,
                    scheduler: str | None = None, resume: bool = False, report: bool = False, progress=None, command: str | None = None,
                    checks: str = DEFAULT_CHECKS, arguments=(), friction: str | None = None, offsets: str = OFFSETS_OFF, safety_net: str = SAFETY_NET_DEFAULT,
                    max_beta_std: float | None = None) -> tuple[str, int]:  # fmt: skip
    """`vestim estimate` on the ``logs`` of :func:`find_logs` (asked for as ``arguments``): the summary and the number that failed.

    ``report``: each log's report and the fleet's.
    """
    from vestim.jobs.common import record_output
    from vestim.physics.params import load_vehicle_file

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: the output of several logs is a folder")
    settings = dict(columns_path=columns_path, initial=initial, max_missing=max_missing, observer=observer, sensors=sensors, report=report, checks=checks, friction=friction,
                    offsets=offsets, safety_net=safety_net, max_beta_std=max_beta_std)  # fmt: skip
    result = estimate_fleet(logs, vehicle_path, out_dir, settings, workers, scheduler, resume, progress)
    vehicle_file = load_vehicle_file(vehicle_path)
    fleet_settings = dict(logs=[str(argument) for argument in arguments], columns=columns_path, observer=observer, sensors=None if sensors is None else sensors.name,
                          friction=friction, offsets=offsets, safety_net=safety_net)  # fmt: skip
    reported = record_output(out_dir, JOB_FLEET, {"fleet": FLEET_TABLE}, vehicle_file, vehicle_file.gains, fleet_settings, command=command, report=report)
    table = result.table
    ok = table[table["status"] == "ok"]
    lines = [
        f"{len(logs)} logs ({result.computed} estimated now, {result.failed} failed) in {result.wall_time:.1f} s; "
        f"{float(np.nansum(ok['duration_s'])) / 3600.0:.2f} h of driving, {int(ok['samples'].sum())} samples",
    ]
    if ok["rmse_vy"].notna().any():
        lines.append(f"against the references: vy RMSE median {np.nanmedian(ok['rmse_vy']):.4g} m/s, worst {np.nanmax(ok['rmse_vy']):.4g} m/s")
    for row in table[table["status"] != "ok"].head(10).itertuples(index=False):
        lines.append(f"  failed: {row.log}: {row.error}")
    lines.append(f"estimates, {FLEET_TABLE} and {FLEET_MARKDOWN} in {out_dir}{reported}")
    return "\n".join(lines), result.failed


def estimate_logs(arguments, vehicle_path: Path, out_path: Path | None = None, columns_path: Path | None = None, initial=None,
                  metrics_path: Path | None = None, max_missing: float | None = None, observer: str = SMO_NAME, sensors=None,
                  workers: int = 2, scheduler: str | None = None, resume: bool = False, report: bool = False,
                  command: str | None = None, make_progress=None, checks: str = DEFAULT_CHECKS, friction: str | None = None,
                  offsets: str = OFFSETS_OFF, safety_net: str = SAFETY_NET_DEFAULT, max_beta_std: float | None = None) -> tuple[str, int]:  # fmt: skip
    """`vestim estimate LOG [LOG ...]`: one log as always, several (or a folder of logs, a glob) as a fleet.

    Returns the summary and the number of logs that failed.  ``make_progress(total)`` gives a
    context manager and a ``progress(done, total)`` callback for a fleet's progress bar.
    """
    from vestim.jobs.logs import estimate_and_write

    if not arguments:
        raise InputError("no log given")
    fleet_dir = FLEET_DIR if out_path is None else Path(out_path)
    logs, fleet = find_logs(arguments, exclude=fleet_dir)  # once: the fleet is estimated from this list
    if not fleet:
        summary = estimate_and_write(
            logs[0].path, vehicle_path, out_path, columns_path, initial, metrics_path, max_missing, observer, sensors, report, command, checks, friction,
            offsets, safety_net, max_beta_std,
        )  # fmt: skip
        return summary, 0
    if metrics_path is not None:
        raise InputError(f"--metrics is for one log; the errors of each log of a fleet are in {FLEET_TABLE}")
    if out_path is not None and Path(out_path).suffix.lower() in (".csv", ".parquet"):
        raise InputError(f"{out_path}: the output of several logs is a folder, not a file")
    import contextlib

    bar, progress = (contextlib.nullcontext(), None) if make_progress is None else make_progress(len(logs))
    with bar:
        return fleet_and_write(logs, vehicle_path, fleet_dir, columns_path, initial, max_missing, observer, sensors, workers, scheduler, resume, report, progress,
                               command, checks, arguments, friction, offsets, safety_net, max_beta_std)  # fmt: skip


__all__ = ["FLEET_COLUMNS", "FleetLog", "FleetResult", "estimate_fleet", "estimate_logs", "estimate_path", "find_logs", "fleet_and_write", "is_signal_folder"]
