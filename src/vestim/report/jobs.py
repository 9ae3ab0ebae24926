"""The page of each job's output: its tables, and the figures its files allow.

One function per job reads the files its manifest lists (:class:`vestim.report.build.Output`)
and returns the sections; :func:`page_for` adds the header every report has (vestim
version, the exact command line, the vehicle file and its values, the date).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vestim.analysis.sweep import REPLAY_SEED, replay_with_seed
from vestim.checks import is_number, parse_toml
from vestim.constants import VERSION
from vestim.errors import InputError, ParameterError, shown
from vestim.io.manifest import JOB_COMPARE, JOB_ESTIMATE, JOB_FLEET, JOB_RELIABILITY, JOB_RUN, JOB_SWEEP, JOB_VALIDATE
from vestim.layout import ESTIMATE_FIELDS, FRICTION_COLUMNS
from vestim.report import figures
from vestim.report.decimate import Buckets
from vestim.report.page import Figure, Page, Section, table_html
from vestim.report.series import estimate_column, series_from_wide

#: What a decimated time-series section says about it.
DECIMATION_NOTE = "Drawn as the min/max envelope of {bucket} samples per point ({samples} samples, {points} points per trace); the full data are in {file}."
#: The error columns of a sweep's runs table that get a histogram.
SWEEP_HISTOGRAMS = ("rmse_vx", "rmse_vy", "rmse_yaw_rate")
#: What a sweep's summary holds that the report uses, and the JSON type of each.
SWEEP_SUMMARY_TYPES = {"percentiles": dict, "worst_runs": list, "influence_on_rmse_vy": dict}
#: What an estimate's page says when the log it was made from is not inside the output folder.
LOG_NOT_READ_NOTE = (
    "The log this estimate was made from ({log}) is not inside the output folder ({folder}): the report reads only inside it, "
    "so the log's inputs and reference are not drawn (write the estimate beside its log, the default, to draw them)."
)


def _time_section(series, max_points: int, heading: str, file_name: str) -> Section:
    made = figures.time_figures(series, max_points)
    buckets = Buckets.for_length(series.t.size, max_points)
    notes = ()
    if buckets.decimated:
        notes = (DECIMATION_NOTE.format(bucket=buckets.size, samples=series.t.size, points=2 * buckets.count, file=file_name),)
    notes += ("Zoom by dragging on any plot (double-click resets); the time axes of all plots move together.",)
    return Section(heading=heading, notes=notes, figures=tuple(Figure(key=key, figure=figure, time=True) for key, figure in made.items()))


def _metrics_table(metrics: dict) -> str:
    """``rmse`` and ``max_abs_error`` per state of a metrics dict as a table."""
    import pandas as pd

    rmse, worst = metrics.get("rmse") or {}, metrics.get("max_abs_error") or {}  # a null table: none recorded
    rows = [{"quantity": state, "RMSE": rmse[state], "max |error|": worst.get(state)} for state in rmse]
    return table_html(pd.DataFrame(rows, columns=["quantity", "RMSE", "max |error|"]))


def _run(output, max_points: int) -> list:
    frame = output.table("timeseries")
    output.columns(frame, "timeseries", ("t", "vx", "vy", "yaw_rate"), numeric=("t", "vx", "vy", "yaw_rate"))
    observer = output.setting("observer", "estimate")
    own = (*(f"{state}_hat" for state in ESTIMATE_FIELDS), *FRICTION_COLUMNS)  # the estimator's columns: its estimates and the friction it used
    frame = frame.rename(columns={column: estimate_column(observer, column) for column in own if column in frame})
    metrics = output.metrics("metrics")
    t_from = metrics.get("t_from")
    return [
        Section("Errors", notes=(f"over t >= {t_from:g} s" if isinstance(t_from, (int, float)) else "",), tables=(_metrics_table(metrics),)),
        _time_section(series_from_wide(frame, source=shown(output.path("timeseries"))), max_points, "Time series", output.manifest.files["timeseries"]),
    ]


def _readable_log(output):
    """``(log, column map or None)`` of an estimate if the report may read them (both inside the output folder), else None."""
    log_path, columns_path = output.setting("log"), output.setting("columns")
    if log_path is None or not output.inside(Path(log_path)) or (columns_path is not None and not output.inside(Path(columns_path))):
        return None
    log = output.folder / log_path
    if not log.exists():
        raise InputError(f"{shown(output.path('estimate'))}: the log it was made from ({shown(log_path)}) is not there any more")
    return log, None if columns_path is None else output.folder / columns_path


def _estimate_frame(output):
    """The estimate beside the log it was made from, as one wide table (a dict of columns: no copy into a DataFrame), and whether the log was read.

    The log is read only from inside the output folder (:class:`~vestim.report.build.Output`);
    otherwise the table holds the estimate alone.
    """
    from vestim.io.columns import load_column_map
    from vestim.physics.params import vehicle_from_dict
    from vestim.pipeline.sources import load_log

    estimate = output.table("estimate")
    output.columns(estimate, "estimate", ("t", "vx_hat", "vy_hat", "yaw_rate_hat"), numeric=("t", "vx_hat", "vy_hat", "yaw_rate_hat"))
    observer = output.setting("observer", "estimate")
    readable = _readable_log(output)
    if readable is None:
        frame = {"t": estimate["t"].to_numpy()}
    else:
        log_path, columns_path = readable
        vehicle = imu = speed_radius = None
        if output.manifest.vehicle_toml:
            where = f"{shown(output.manifest_file)}: vehicle_toml"
            vehicle_file = vehicle_from_dict(parse_toml(output.manifest.vehicle_toml, where, ParameterError), where)
            vehicle, imu, speed_radius = vehicle_file.vehicle, vehicle_file.imu, vehicle_file.speed_radius
        log = load_log(log_path, None if columns_path is None else load_column_map(columns_path), vehicle, imu, speed_radius=speed_radius)
        if len(log) != len(estimate):
            raise InputError(f"{shown(output.path('estimate'))}: damaged output ({len(estimate)} rows, its log {shown(log_path)} has {len(log)})")
        frame = {name: values for name, values in log.columns.items() if np.ndim(values) == 1}
    for column in estimate.columns:
        if column != "t":
            frame[estimate_column(observer, column)] = estimate[column].to_numpy()
    return frame, readable is not None


def _estimate(output, max_points: int) -> list:
    frame, log_read = _estimate_frame(output)
    sections = []
    if output.manifest.metrics:
        sections.append(Section("Errors against the log's reference", tables=(_metrics_table(output.manifest.metrics),)))
    notes = ()
    if not log_read:
        notes = (LOG_NOT_READ_NOTE.format(log=output.setting("log", "none recorded"), folder=output.folder),)
    elif output.setting("sensors"):
        notes = (f"The estimate was made on the log's signals passed through the sensor model '{output.setting('sensors')}'; the inputs drawn are the log's.",)
    series = series_from_wide(frame, truth_label="reference", source=shown(output.path("estimate")))
    section = _time_section(series, max_points, "Time series", output.manifest.files["estimate"])
    sections.append(Section(section.heading, notes=notes + section.notes, figures=section.figures))
    return sections


def _compare(output, max_points: int) -> list:
    table = output.table("comparison")
    output.columns(table, "comparison", ("estimator",))
    series = series_from_wide(output.table("estimates"), truth_label=output.setting("truth_label", "truth"), source=shown(output.path("estimates")))
    t_from = output.setting("t_from")
    note = f"errors over t >= {t_from:g} s" if isinstance(t_from, (int, float)) else ""
    return [
        Section("Comparison", notes=(note,), tables=(table_html(table),)),
        _time_section(series, max_points, "Time series", output.manifest.files["estimates"]),
    ]


def _validate(output, max_points: int) -> list:
    table = output.table("validation")
    output.columns(table, "validation", ("estimator",))
    split = output.setting("split")
    markers = ((float(split), "split: fit | score"),) if isinstance(split, (int, float)) else ()
    series = series_from_wide(output.table("estimates"), truth_label="reference", markers=markers, source=shown(output.path("estimates")))
    fit = output.setting("fit_summary")
    return [
        Section("Validation", notes=(f"fitted on t < {split:g} s, scored on t >= {split:g} s" if markers else "",), tables=(table_html(table, "{:.3f}"),),
                preformatted=(fit,) if isinstance(fit, str) else ()),
        _time_section(series, max_points, "Time series", output.manifest.files["estimates"]),
    ]  # fmt: skip


def _sweep_summary(output) -> dict:
    """A sweep's summary, the parts the report uses checked (:data:`SWEEP_SUMMARY_TYPES`, the correlations numbers)."""
    summary = output.json("summary")
    where = shown(output.path("summary"))
    for key, kind in SWEEP_SUMMARY_TYPES.items():
        if key in summary and not isinstance(summary[key], kind):
            raise InputError(f"{where}: damaged output ({key} must be a {'table' if kind is dict else 'list'})")
    for name, value in summary.get("influence_on_rmse_vy", {}).items():
        if not is_number(value):
            raise InputError(f"{where}: damaged output (influence_on_rmse_vy.{shown(name)} must be a finite number)")
    return summary


def _sweep(output, max_points: int) -> list:
    import pandas as pd

    runs = output.table("runs")
    summary = _sweep_summary(output)
    draws = [column.removeprefix("draw_") for column in runs.columns if column.startswith("draw_")]
    output.columns(runs, "runs", ("run", "seed", "status", *SWEEP_HISTOGRAMS), numeric=(*SWEEP_HISTOGRAMS, *(f"draw_{name}" for name in draws)))
    ok = runs[runs["status"] == "ok"]
    percentiles = pd.DataFrame(
        [{"quantity": name, **values} for name, values in summary.get("percentiles", {}).items() if isinstance(values, dict)],
    )
    replay = output.setting("replay", f"vestim run SCENARIO --seed {REPLAY_SEED}")
    worst = pd.DataFrame([{**run, "replay": replay_with_seed(replay, run.get("seed"))} for run in summary.get("worst_runs", []) if isinstance(run, dict)])
    made = [Figure("histograms", figures.histograms_figure(ok, list(SWEEP_HISTOGRAMS), f"{len(ok)} runs ({len(runs) - len(ok)} failed)"))]
    if draws and len(ok):
        made.append(Figure("influence", figures.influence_figure(ok, draws, "rmse_vy", summary.get("influence_on_rmse_vy", {}))))
    return [
        Section("Percentiles", tables=(table_html(percentiles),)),
        Section("Worst runs (vy RMSE)", notes=("Each replays alone with the command shown.",), tables=(table_html(worst),)),
        Section("Distributions", figures=tuple(made)),
    ]


def _reliability(output, max_points: int) -> list:
    table = output.table("reliability")
    output.columns(table, "reliability", ("case", "estimator", "recovery_time", "rmse_vy_during"), numeric=("recovery_time", "rmse_vy_during"))
    return [
        Section("Faults and edge scenarios", notes=("recovery time: both errors back within 0.5 m/s for good after the window; blank: never",),
                tables=(table_html(table),)),
        Section("Recovery", figures=(
            Figure("recovery", figures.grouped_bars_figure(table, "case", "estimator", "recovery_time", "recovery time after each case's window", "recovery time [s]")),
            Figure("errors-during", figures.grouped_bars_figure(table, "case", "estimator", "rmse_vy_during", "vy RMSE during each window", "vy RMSE [m/s]")),
        )),
    ]  # fmt: skip


#: The columns of a fleet's table the report shows.
FLEET_SHOWN = ("log", "status", "samples", "duration_s", "flagged_samples", "rmse_vx", "rmse_vy", "rmse_beta", "error")
#: The errors of a fleet's table that get a histogram.
FLEET_ERRORS = ("rmse_vx", "rmse_vy", "rmse_beta")


def _fleet(output, max_points: int) -> list:
    table = output.table("fleet")
    output.columns(table, "fleet", FLEET_SHOWN, numeric=FLEET_ERRORS)
    ok = table[table["status"] == "ok"]
    notes = (f"{len(table)} logs, {len(ok)} estimated, {len(table) - len(ok)} failed; each log's estimate, manifest (and report) beside it under this folder",)
    sections = [Section("Logs", notes=notes, tables=(table_html(table[list(FLEET_SHOWN)]),))]
    scored = [column for column in FLEET_ERRORS if ok[column].notna().any()]
    if scored:
        sections.append(Section("Errors across the fleet", figures=(Figure("fleet-errors", figures.histograms_figure(ok, scored, "errors against each log's reference")),)))
    return sections


#: job -> the function that builds its sections.
_SECTIONS = {JOB_RUN: _run, JOB_ESTIMATE: _estimate, JOB_COMPARE: _compare, JOB_VALIDATE: _validate, JOB_SWEEP: _sweep, JOB_RELIABILITY: _reliability, JOB_FLEET: _fleet}


def _title(manifest) -> str:
    subject = {JOB_RUN: "scenario", JOB_COMPARE: "source", JOB_SWEEP: "scenario", JOB_ESTIMATE: "log", JOB_VALIDATE: "log"}.get(manifest.job)
    value = manifest.settings.get(subject) if subject else None
    return f"vestim {manifest.job}" + (f": {Path(value).name if manifest.job in (JOB_ESTIMATE, JOB_VALIDATE) else value}" if value else "")


def page_for(output, max_points: int) -> Page:
    """The page of ``output``: the header, then the job's sections."""
    manifest = output.manifest
    header = {
        "command": manifest.command or "(called from Python)",
        "made": manifest.created,
        "vestim": manifest.vestim_version + ("" if manifest.vestim_version == VERSION else f" (report by vestim {VERSION})"),
        "vehicle file": manifest.vehicle_source or "(none)",
        "output": str(output.folder),
    }
    settings = {key: value for key, value in manifest.settings.items() if key not in ("fit_summary", "replay", "truth_label", "warnings") and value is not None}
    if settings:
        header["settings"] = ", ".join(f"{key} = {value}" for key, value in settings.items())
    said = manifest.settings.get("warnings") or []
    warned = (Section("Warnings", notes=tuple(shown(str(line)) for line in said)),) if said else ()  # what the job warned about, where a reader looks
    return Page(title=_title(manifest), header=header, sections=(*warned, *_SECTIONS[manifest.job](output, max_points)), vehicle_toml=manifest.vehicle_toml)


__all__ = ["page_for"]
