"""The jobs on recorded drives: `vestim estimate`, `fit-tyre`, `calibrate`, `calibrate-uncertainty`, `tune` and `validate`."""

from __future__ import annotations

import contextlib
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vestim.analysis.identify import fit_tyres, plot_fit
from vestim.analysis.tune import DEFAULT_TRIALS, tune
from vestim.analysis.validation import TUNED_SUFFIX, plot_validation, validate
from vestim.errors import InputError, VestimWarning, shown
from vestim.estimators import get
from vestim.estimators.friction import FRICTION_ESTIMATE_MODE
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.estimators.smo_equations import limit_cycle_warning
from vestim.io.columns import load_column_map
from vestim.io.files import table_writer, write_json, write_table, write_text
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.io.manifest import JOB_ESTIMATE, JOB_VALIDATE, MANIFEST_NAME, manifest_path
from vestim.io.logs import MAX_MISSING, Log
from vestim.io.readers import release_arrow_memory
from vestim.layout import ESTIMATE_FIELDS, per_wheel
from vestim.estimators.offsets import OFFSETS_OFF
from vestim.estimators.safety_net import SAFETY_NET_DEFAULT
from vestim.jobs.common import RUNS_DIR, offset_tracking, offsets_summary, output_set, record_output, recorded_warnings
from vestim.physics.params import load_vehicle_file
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE, noisier_than_assumed
from vestim.physics.vehicle_writer import vehicle_file_to_toml
from vestim.physics.prefilter import sample_rate
from vestim.pipeline.log_stream import estimate_parts, noise_head
from vestim.pipeline.outputs import refuse_overwriting_inputs
from vestim.pipeline.sources import cut_log, load_log, log_parts, prefiltered_log
from vestim.pipeline.tables import side_by_side


#: The files of a validation's output folder the manifest lists: role -> name.
VALIDATE_FILES = {"validation": "validation.csv", "estimates": "estimates.parquet", "fitted_vehicle": "fitted_vehicle.toml"}
#: The other files a validation writes in its output folder.
VALIDATE_OTHER_FILES = ("validation.md", "tyre_fit.png", "sideslip.png")


def validation_estimates(result, log):
    """Every scored estimator's estimate beside the log's reference and inputs (:func:`vestim.pipeline.tables.side_by_side`)."""
    from vestim.estimators import get

    inputs = {name: log.columns[name] for name in ("ax", "ay", "steer", *per_wheel("omega"), *per_wheel("mu")) if name in log.columns}
    truth = {name: log.columns[name] for name in ESTIMATE_FIELDS}
    results = {name: (estimate, get(name.removesuffix(TUNED_SUFFIX)).estimates) for name, estimate in result.estimates.items()}
    return side_by_side(log.columns["t"], truth, inputs, results)


def default_estimate_path(log_path: Path) -> Path:
    """``LOG`` stem + ``_estimate.csv``, next to the log."""
    log_path = Path(log_path)
    name = log_path.name if log_path.is_dir() else log_path.stem
    return log_path.parent / f"{name}_estimate.csv"


def _vehicle_input(vehicle_file) -> Path | None:
    """The vehicle file's path as an input the outputs may not replace (None for the default vehicle)."""
    return None if vehicle_file.source.startswith("<") else Path(vehicle_file.source)


def _retire_manifest(output: Path) -> None:
    """Remove ``output``'s manifest before its files are replaced.

    Killed half-way, the output then has no manifest (`vestim report` refuses it) rather than
    one that labels the new files with the old settings.
    """
    manifest_path(output).unlink(missing_ok=True)


def _read(log_path: Path, columns_path: Path | None, vehicle_file, prefiltered: bool = True):
    """The log read with the vehicle file's ``[imu]``, and through its ``[prefilter]`` unless ``prefiltered`` is false (a fit measures the noise first)."""
    column_map = None if columns_path is None else load_column_map(columns_path)
    return load_log(log_path, column_map, vehicle_file.vehicle, vehicle_file.imu, vehicle_file.prefilter if prefiltered else None, vehicle_file.speed_radius)


@dataclass(frozen=True)
class EstimateRecord:
    """What estimating one log gave: where it went, how long the log is, how its samples fared, its errors."""

    estimate: Path  # the estimate file written
    samples: int
    duration: float  # s, last minus first sample time
    status_counts: dict  # status label -> samples
    metrics: dict | None  # against the log's reference, if it has one
    seconds: float  # the estimation's wall time (not the reading and writing)
    report_line: str = ""  # "\nreport in ..." with a report
    friction: str = ""  # "known", or what was estimated ("estimate: mu_hat 0.62 at the end, adapting 31% of the samples")
    offsets: str = ""  # "", or the sensor offsets removed at the end ("; offsets at the end: ax ... ")
    safety_net: str = ""  # "off", or how the safety net led ("wheels lead vx on 62% of the samples, vy kept 0.93 on average")


def friction_summary(mode: str, last_mu, adapting: float) -> str:
    """One phrase on the friction an estimate used: ``known``, or its last value (``last_mu``, per wheel) and how often (``adapting``, a fraction) it adapted."""
    if mode != FRICTION_ESTIMATE_MODE or last_mu is None or not np.isfinite(last_mu).any():
        return mode
    return f"estimated (mu_hat {np.nanmax(last_mu):.3g} at the end, adapting {100 * adapting:.0f}% of the samples)"


def estimate_log_file(
    log_path: Path, vehicle_file, out_path: Path, columns_path: Path | None = None, initial=None, max_missing: float | None = None,
    observer: str = SMO_NAME, sensors=None, report: bool = False, command: str | None = None, checks: str = DEFAULT_CHECKS,
    friction: str | None = None, offsets: str = OFFSETS_OFF, safety_net: str = SAFETY_NET_DEFAULT, max_beta_std: float | None = None,
) -> EstimateRecord:  # fmt: skip
    """Read one log, estimate its state, write the estimate, its manifest (and report): the record.

    The log is read twice, a part at a time (:func:`vestim.pipeline.log_stream.estimate_parts`),
    and its estimate written as it is made, so the memory does not grow with the log's length;
    with ``sensors`` (a "what if": the sensor model's draws span the whole log) it is read whole.
    ``friction``: ``known``, ``estimate`` or None (``known`` if the log has friction columns, else ``estimate``);
    ``offsets``: ``off`` or ``estimate`` (the sensor offsets estimated and removed, with the file's ``[offsets]`` settings);
    ``safety_net``: ``on`` or ``off``, the safety net after the estimator (:mod:`vestim.estimators.safety_net`);
    ``max_beta_std`` [rad]: a sample whose ``beta_std`` exceeds it is ``low-confidence`` (None: none).
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() not in (".csv", ".parquet"):
        raise InputError(f"{shown(out_path)}: the estimate is written as .csv or .parquet")
    refuse_overwriting_inputs([out_path, manifest_path(out_path)], [log_path, _vehicle_input(vehicle_file), columns_path])
    max_missing = MAX_MISSING if max_missing is None else max_missing
    estimator = get(observer, "estimator")
    column_map = None if columns_path is None else load_column_map(columns_path)
    prefilter = vehicle_file.prefilter
    if sensors is None:
        raw_parts = lambda: log_parts(log_path, column_map, vehicle_file.vehicle, vehicle_file.imu, speed_radius=vehicle_file.speed_radius)  # noqa: E731
        open_parts = lambda: log_parts(log_path, column_map, vehicle_file.vehicle, vehicle_file.imu, prefilter=prefilter, speed_radius=vehicle_file.speed_radius)  # noqa: E731
    else:
        log = _read(log_path, columns_path, vehicle_file, prefiltered=False)
        noisy = Log(columns=sensors.apply(log.columns), source=log.source)
        filtered = prefiltered_log(noisy, prefilter)  # the noise, then the filter
        raw_parts, open_parts = (lambda: cut_log(noisy)), (lambda: cut_log(filtered))

    def scanned(scan):  # the settings follow from [sensors]: are they right?
        if checks != "off" and vehicle_file.gains is None and vehicle_file.filter is None:
            head, gain = scan.noise_head, 1.0
            if prefilter is not None:  # measured in front of the filter, scaled by its gain
                head = noise_head(raw_parts())
                gain = prefilter.noise_gain(sample_rate(head["t"]), scan.source)
            noisier = noisier_than_assumed(head, vehicle_file.sensors or ESP_SENSOR_NOISE, scan.source, gain)
            if noisier is not None:
                warnings.warn(noisier, VestimWarning, stacklevel=4)
        if checks != "off" and estimator.name == SMO_NAME and vehicle_file.gains is not None:  # a check of the file against the log's rate
            cycling = limit_cycle_warning(vehicle_file.vehicle, vehicle_file.gains, sample_rate(scan.noise_head["t"]), shown(vehicle_file.source))
            if cycling is not None:
                warnings.warn(cycling, VestimWarning, stacklevel=4)

    # the output appears with the first estimated part (a log the scan refuses leaves no file, nor folder);
    # the labels as text: a dictionary column's memory grows with the rows
    with recorded_warnings() as said, table_writer(out_path, text_labels=True) as writer:
        outcome = estimate_parts(
            open_parts, str(log_path), estimator, vehicle_file.vehicle, estimator.pick_options(vehicle_file.filter_tuning, vehicle_file.observer_gains),
            initial, max_missing, checks, friction, vehicle_file.friction, offset_tracking(offsets, vehicle_file),
            write=lambda part: writer.write(part.to_arrow()), scanned=scanned, safety_net=safety_net, uncertainty=vehicle_file.uncertainty, max_beta_std=max_beta_std,
        )  # fmt: skip
        _retire_manifest(out_path)  # the new estimate replaces the old one as this block ends; its manifest follows
    release_arrow_memory()
    settings = dict(
        log=Path(log_path).resolve(), columns=None if columns_path is None else Path(columns_path).resolve(), observer=observer,
        sensors=None if sensors is None else sensors.name, initial=None if initial is None else list(initial), max_missing=max_missing, checks=checks,
        friction=outcome.friction, offsets=offsets, safety_net=safety_net, max_beta_std=max_beta_std, warnings=said,
    )  # fmt: skip
    reported = record_output(out_path, JOB_ESTIMATE, {"estimate": out_path.name}, vehicle_file, vehicle_file.gains, settings, outcome.metrics, command, report)
    return EstimateRecord(
        estimate=out_path, samples=outcome.samples, duration=outcome.duration, status_counts=outcome.status_counts, metrics=outcome.metrics,
        seconds=outcome.seconds, report_line=reported, friction=friction_summary(outcome.friction, outcome.last_mu, outcome.adapting),
        offsets=offsets_summary(None if outcome.last_offsets is None else outcome.last_offsets[None, :]), safety_net=outcome.net.summary(),
    )  # fmt: skip


def estimate_and_write(
    log_path: Path,
    vehicle_path: Path,
    out_path: Path | None = None,
    columns_path: Path | None = None,
    initial: tuple[float, float, float] | None = None,
    metrics_path: Path | None = None,
    max_missing: float | None = None,
    observer: str = SMO_NAME,
    sensors=None,
    report: bool = False,
    command: str | None = None,
    checks: str = DEFAULT_CHECKS,
    friction: str | None = None,
    offsets: str = OFFSETS_OFF,
    safety_net: str = SAFETY_NET_DEFAULT,
    max_beta_std: float | None = None,
) -> str:
    """Read a log, estimate its state, write the estimate (and metrics); return a summary.

    ``initial`` is the initial estimate (vx, vy, yaw rate) or None (from the first sample);
    ``observer`` a registered estimator's name; ``sensors`` a sensor model to pass the log's
    signals through first (a "what if"), or None.  Beside the estimate go its manifest
    (``<stem>.manifest.json``) and, with ``report``, ``<stem>.report.html``; ``command`` is
    the command line the manifest records.
    """
    vehicle_file = load_vehicle_file(vehicle_path)
    out_path = default_estimate_path(log_path) if out_path is None else Path(out_path)
    refuse_overwriting_inputs([out_path, manifest_path(out_path), metrics_path], [log_path, vehicle_path, columns_path])
    record = estimate_log_file(log_path, vehicle_file, out_path, columns_path, initial, max_missing, observer, sensors, report, command, checks, friction, offsets,
                               safety_net, max_beta_std)  # fmt: skip
    held = record.samples - record.status_counts.get("ok", 0)
    lines = [
        f"{log_path}: {record.samples} samples estimated in {record.seconds:.2f} s ({1e9 * record.seconds / record.samples:.0f} ns/sample); "
        f"{held} samples held or flagged (status column); friction {record.friction}{record.offsets}; safety net: {record.safety_net}; estimate in {out_path}"
    ]
    if record.metrics is not None:
        rmse, worst = record.metrics["rmse"], record.metrics["max_abs_error"]
        units = {"vx": "m/s", "vy": "m/s", "beta": "rad"}
        lines.append("against the reference: " + "; ".join(_scored(k, rmse[k], worst[k], units[k]) for k in rmse))
        if metrics_path is not None:
            write_json(metrics_path, record.metrics)
            lines.append(f"metrics in {metrics_path}")
    elif metrics_path is not None:
        lines.append(f"no reference vx/vy in the log: {metrics_path} not written")
    return "\n".join(lines) + record.report_line


def _scored(state: str, rmse: float | None, worst: float | None, unit: str) -> str:
    """One state's errors for the summary (None: not scored, ErrorSums.metrics)."""
    return f"{state} not scored" if rmse is None or worst is None else f"{state} RMSE {rmse:.4g} {unit}, max {worst:.4g} {unit}"


def fit_tyre_and_write(log_path: Path, vehicle_path: Path, out_path: Path | None = None, plot_path: Path | None = None,
                       columns_path: Path | None = None, until: float | None = None) -> str:  # fmt: skip
    """Fit the lateral tyre curves of a drive; write the fitted vehicle file and the figure."""
    out_path = Path(log_path).parent / f"{Path(log_path).stem}_fitted.toml" if out_path is None else Path(out_path)
    refuse_overwriting_inputs([out_path, plot_path], [log_path, vehicle_path, columns_path])
    vehicle_file = load_vehicle_file(vehicle_path)
    log = _read(log_path, columns_path, vehicle_file, prefiltered=False)
    fit = fit_tyres(log, vehicle_file.vehicle, until, vehicle_file.prefilter)
    header = f"# vestim fit-tyre {shown(log_path)} (t < {fit.until:g} s), from {shown(vehicle_path)}\n" + "".join(f"# {line}\n" for line in fit.summary().splitlines())
    write_text(out_path, vehicle_file_to_toml(fit.vehicle_file(vehicle_file), header))
    if plot_path is not None:
        plot_fit(fit, plot_path)
    return fit.summary() + f"\nfitted vehicle in {out_path}"


def calibrate_and_write(log_path: Path, vehicle_path: Path, out_path: Path, columns_path: Path | None = None) -> str:
    """`vestim calibrate`: measure the IMU's mounting and the wheel speeds' delay on a drive; write the vehicle file with the measured ``[imu]``."""
    from vestim.analysis.mounting import calibrate_mounting

    out_path = Path(out_path)
    refuse_overwriting_inputs([out_path], [log_path, vehicle_path, columns_path])
    vehicle_file = load_vehicle_file(vehicle_path)
    column_map = None if columns_path is None else load_column_map(columns_path)
    log = load_log(log_path, column_map, vehicle_file.vehicle, speed_radius=vehicle_file.speed_radius)  # in the IMU's own axes, where it sits: the fit knows its lever arm
    calibration = calibrate_mounting(log, vehicle_file.vehicle, vehicle_file.imu)
    header = f"# vestim calibrate {shown(log_path)}, from {shown(vehicle_path)}\n" + "".join(f"# {line}\n" for line in calibration.summary().splitlines())
    write_text(out_path, vehicle_file_to_toml(calibration.vehicle_file(vehicle_file), header))
    return calibration.summary() + f"\nvehicle file with the measured [imu] in {out_path}"


def calibrate_uncertainty_and_write(log_path: Path, vehicle_path: Path, out_path: Path, columns_path: Path | None = None, observer: str = SMO_NAME,
                                    until: float | None = None) -> str:  # fmt: skip
    """Calibrate the intervals of ``observer`` on a drive with a reference; write the vehicle file with the calibrated ``[uncertainty]``."""
    from vestim.analysis.calibration import calibrate_uncertainty

    out_path = Path(out_path)
    refuse_overwriting_inputs([out_path], [log_path, vehicle_path, columns_path])
    vehicle_file = load_vehicle_file(vehicle_path)
    get(observer, "estimator")
    calibration = calibrate_uncertainty(_read(log_path, columns_path, vehicle_file), vehicle_file, observer, until)
    header = f"# vestim calibrate-uncertainty {shown(log_path)} --observer {observer}, from {shown(vehicle_path)}\n# {calibration.summary()}\n"
    write_text(out_path, vehicle_file_to_toml(calibration.vehicle_file(vehicle_file), header))
    return calibration.summary() + f"\ncalibrated vehicle in {out_path}"


def validate_and_write(log_path: Path, vehicle_path: Path, split: float, out_dir: Path | None = None, columns_path: Path | None = None,
                       report: bool = False, command: str | None = None, checks: str = DEFAULT_CHECKS, friction: str | None = None,
                       trials: int = DEFAULT_TRIALS, seed: int = 0, make_progress=None, offsets: str = OFFSETS_OFF) -> str:  # fmt: skip
    """The fit-tune-evaluate protocol on a drive; writes the table, the estimates, the fitted (and tuned) vehicle, figures, the manifest (and the report)."""
    started = time.perf_counter()
    out_dir = RUNS_DIR / f"validate-{Path(log_path).stem}" if out_dir is None else Path(out_dir)
    written = [*VALIDATE_FILES.values(), *VALIDATE_OTHER_FILES, MANIFEST_NAME]
    refuse_overwriting_inputs([out_dir / name for name in written], [log_path, vehicle_path, columns_path])
    vehicle_file = load_vehicle_file(vehicle_path)
    bar, progress = (contextlib.nullcontext(), None) if make_progress is None or trials == 0 else make_progress()
    with recorded_warnings() as said:
        log = _read(log_path, columns_path, vehicle_file, prefiltered=False)  # validate prefilters it after the fit
        with bar:
            result = validate(log, vehicle_file, split, checks, friction, trials, seed, progress, offset_tracking(offsets, vehicle_file))
    with output_set(out_dir):  # its old manifest goes first; the set is whole, or none of it is new
        write_table(out_dir / VALIDATE_FILES["validation"], pd.DataFrame(result.rows))
        write_text(out_dir / VALIDATE_OTHER_FILES[0], result.to_markdown())
        summary = result.fit.summary() + ("" if result.tuning is None else "\n" + result.tuning.summary())
        write_text(out_dir / VALIDATE_FILES["fitted_vehicle"], vehicle_file_to_toml(result.vehicle_file, "".join(f"# {line}\n" for line in summary.splitlines())))
        plot_fit(result.fit, out_dir / VALIDATE_OTHER_FILES[1])
        plot_validation(result, out_dir / VALIDATE_OTHER_FILES[2])
        write_table(out_dir / VALIDATE_FILES["estimates"], validation_estimates(result, log))
        settings = dict(
            log=Path(log_path).resolve(), columns=None if columns_path is None else Path(columns_path).resolve(), split=split, fit_summary=summary,
            friction=friction, trials=trials, seed=seed, offsets=offsets, warnings=said,
        )  # fmt: skip
        reported = record_output(out_dir, JOB_VALIDATE, VALIDATE_FILES, result.vehicle_file, result.vehicle_file.gains, settings, command=command, report=report)
    tuned = "".join(f"{name} settings chosen on the fit part: {options}\n" for name, options in result.tuned.items())
    removed = offsets_summary(result.offsets, "sensor offsets learnt online and removed before every estimator; at the end: ") + ("" if result.offsets is None else "\n")
    return (
        f"{log_path}: fitted and tuned on t < {split:g} s, scored on t >= {split:g} s\n{summary}\n{removed}"
        f"{tuned}{result.to_markdown()}{time.perf_counter() - started:.1f} s; files in {out_dir}{reported}"
    )


def tune_and_write(log_path: Path, vehicle_path: Path, out_path: Path, columns_path: Path | None = None, until: float | None = None,
                   trials: int = DEFAULT_TRIALS, seed: int = 0, friction: str | None = None, make_progress=None, checks: str = DEFAULT_CHECKS,
                   offsets: str = OFFSETS_OFF) -> str:  # fmt: skip
    """`vestim tune`: choose the estimators' settings on ``t < until`` and write the vehicle file with its ``[observer]`` and ``[filter]`` tables."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".toml":
        raise InputError(f"{shown(out_path)}: the tuned vehicle file is written as .toml")
    refuse_overwriting_inputs([out_path], [log_path, vehicle_path, columns_path])
    vehicle_file = load_vehicle_file(vehicle_path)
    log = _read(log_path, columns_path, vehicle_file)
    bar, progress = (contextlib.nullcontext(), None) if make_progress is None else make_progress()
    with bar:
        result = tune(log, vehicle_file, until, trials, seed, friction, progress, checks, offset_tracking(offsets, vehicle_file))
    header = f"# vestim tune {shown(log_path)} (t < {result.until:g} s), from {shown(vehicle_path)}\n" + "".join(f"# {line}\n" for line in result.summary().splitlines())
    write_text(out_path, vehicle_file_to_toml(result.vehicle_file, header))
    return result.summary() + f"\ntuned vehicle file in {out_path}"


__all__ = ["calibrate_and_write", "calibrate_uncertainty_and_write", "estimate_and_write", "estimate_log_file", "fit_tyre_and_write", "tune_and_write", "validate_and_write"]
