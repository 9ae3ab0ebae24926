"""Whole jobs behind the CLI subcommands: run, measure, write the files."""

from __future__ import annotations

import contextlib
import math
import threading
import time
from pathlib import Path

import numpy as np

from vestim.io.files import write_json, write_table, write_text
from vestim.physics.params import default_vehicle_file, load_vehicle_file
from vestim.simulation.scenarios import get_scenario
from vestim.simulation.loop import PAPER_STEP, run_scenario

#: Default parent folder of `vestim run` outputs.
RUNS_DIR = Path("runs")


def _vehicle_and_gains(scenario, vehicle_path):
    """The truth's vehicle file and the observer gains: the file's [observer] if it has one, else the scenario's."""
    vehicle_file = default_vehicle_file() if vehicle_path is None else load_vehicle_file(vehicle_path)
    gains = vehicle_file.gains if vehicle_path is not None and vehicle_file.gains is not None else scenario.gains
    return vehicle_file, gains


def run_and_write(
    scenario_name: str,
    out_dir: Path | None = None,
    vehicle_path: Path | None = None,
    dt: float | None = None,
    observer_rate: float | None = None,
    plots: bool = True,
    make_progress=None,
    observer: str = "smo",
    sensors_spec: str | None = None,
) -> str:
    """Run a scenario and write ``timeseries.csv``, ``metrics.json`` and figures into ``out_dir``.

    Everything is validated before anything is written; each file is written atomically.

    Returns
    -------
    str
        A short human-readable summary (errors and where the files are).
    """
    from vestim.estimators import ESTIMATORS
    from vestim.errors import InputError

    if observer not in ESTIMATORS:
        raise InputError(f"unknown observer '{observer}' (known: {', '.join(ESTIMATORS)})")
    from vestim.simulation.sensors import load_sensors

    started = time.perf_counter()
    scenario = get_scenario(scenario_name)
    vehicle_file, gains = _vehicle_and_gains(scenario, vehicle_path)
    sensors = None if sensors_spec is None else load_sensors(sensors_spec)
    dt = PAPER_STEP if dt is None else dt
    out_dir = RUNS_DIR / scenario.name if out_dir is None else Path(out_dir)

    bar, progress = (None, None) if make_progress is None else make_progress(int(round(scenario.duration / dt)))
    # the writers' start-up (pandas, matplotlib and its font) and the figures of the inputs in a
    # thread while the simulation runs without the GIL; started after the first chunk, when the
    # kernels are loaded (numba's load is Python, and a thread beside it would slow it down by as
    # much as it saves)
    warm_up = _WriterWarmUp(scenario, dt, plots)

    def progress_and_warm_up(fraction):
        warm_up.start()
        if progress is not None:
            progress(fraction)

    with contextlib.nullcontext() if bar is None else bar:
        result = run_scenario(scenario, vehicle_file.vehicle, gains, dt=dt, observer_rate=observer_rate, progress=progress_and_warm_up)
    wheel_pixels = warm_up.wheel_pixels(result)  # joins the thread: matplotlib is then used by this one only

    if observer != "smo" or sensors is not None:
        result = replace_estimates(result, scenario, vehicle_file.vehicle, observer, gains, sensors)
    metrics = result.metrics()
    metrics["observer"] = observer
    metrics["sensors"] = None if sensors is None else sensors.name
    metrics["scenario"] = scenario.name
    metrics["dt"] = dt
    metrics["observer_rate"] = observer_rate
    metrics["simulation_wall_time"] = result.wall_time
    write_table(out_dir / "timeseries.csv", result.to_pandas())
    write_json(out_dir / "metrics.json", metrics)
    if plots:
        from vestim.plots import plot_simulation

        plot_simulation(result, out_dir, wheel_pixels)
    elapsed = time.perf_counter() - started
    rmse, worst = metrics["rmse"], metrics["max_abs_error"]
    return (
        f"{scenario.name}: RMSE (t >= {metrics['t_from']:g} s) vx {rmse['vx']:.3g} m/s, vy {rmse['vy']:.3g} m/s, "
        f"yaw rate {rmse['yaw_rate']:.3g} rad/s; max |error| vx {worst['vx']:.3g} m/s, vy {worst['vy']:.3g} m/s, "
        f"yaw rate {worst['yaw_rate']:.3g} rad/s; {elapsed:.1f} s; files in {out_dir}"
    )


class _WriterWarmUp:
    """A head start for the writers of :func:`run_and_write`, in a thread started by :meth:`start`.

    It imports pandas and, if there will be figures, loads matplotlib's font and draws the
    figures of the inputs (steering, torques, friction) from :func:`vestim.simulation.loop.recorded_inputs`.
    Only a head start: a failure here is left to the writers themselves, which import the
    same modules and draw the same figures again, and report their errors as usual.
    """

    def __init__(self, scenario, dt: float, plots: bool):
        self._scenario = scenario
        self._dt = dt
        self._plots = plots
        self._thread = threading.Thread(target=self._run, name="vestim-warm-up", daemon=True)
        self._inputs = None
        self._pixels = None

    def start(self) -> None:
        """Start the thread (again: nothing)."""
        if self._thread.ident is None:
            self._thread.start()

    def _run(self) -> None:
        try:
            import pandas  # noqa: F401  (timeseries.csv)

            if self._plots:
                from vestim.plots import draw_wheel_figures, warm_up
                from vestim.simulation.loop import recorded_inputs

                warm_up()
                inputs = recorded_inputs(self._scenario, self._dt)
                self._pixels = draw_wheel_figures(inputs, self._scenario.name)
                self._inputs = inputs
        except Exception:  # noqa: BLE001 - the writers import and draw again where their errors are reported
            pass

    def wheel_pixels(self, result):
        """Wait for the thread; the figures it drew if they show ``result``'s inputs, else None."""
        if self._thread.ident is not None:
            self._thread.join()
        if self._inputs is None or result.scenario != self._scenario.name:
            return None
        if any(not np.array_equal(result.columns[name], values) for name, values in self._inputs.items()):
            return None  # not what the run recorded (it cannot differ, but the figures must show the run)
        return self._pixels


def replace_estimates(result, scenario, vehicle, observer: str, gains=None, sensors=None):
    """The run's estimates made again on its recorded 1 kHz sensors: by ``observer``, through ``sensors``.

    With a sensor model the faulty signals are added as ``<signal>_measured`` columns.
    """
    import dataclasses

    from vestim.analysis.compare import measurement_rows_from_columns
    from vestim.estimators import ESTIMATORS

    columns = dict(result.columns)
    sensed = columns if sensors is None else sensors.apply(columns)
    rows = measurement_rows_from_columns(sensed, scenario.observer_friction)
    extra = {"gains": gains} if observer == "smo" and gains is not None else {}
    estimate = ESTIMATORS[observer](scenario.observer_vehicle(vehicle), columns["t"], rows, initial=scenario.observer_initial, **extra)
    if sensors is not None:
        from vestim.simulation.sensors import CHANNELS

        columns.update({f"{channel}_measured": sensed[channel] for channel in CHANNELS})
    columns.update(vx_hat=estimate.vx, vy_hat=estimate.vy, yaw_rate_hat=estimate.yaw_rate)
    return dataclasses.replace(result, columns=columns, estimator=observer)


def parse_gains(text: str | None, base):
    """``"k_vx,k_vy,k_r"`` (three numbers) replacing the gains of ``base``; None keeps ``base``."""
    from vestim.errors import InputError

    if text is None:
        return base
    parts = text.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise InputError(f"--gains must be three numbers k_vx,k_vy,k_r, got {text!r}")
    return base.replace(k_vx=values[0], k_vy=values[1], k_r=values[2])


def stability_and_write(
    vehicle_path: Path | None = None,
    gains_text: str | None = None,
    envelope_path: Path | None = None,
    json_path: Path | None = None,
    plot_path: Path | None = None,
    trials: int = 200,
) -> str:
    """Run the stability analysis; write the JSON and the figure if asked; return the report text."""
    from vestim.physics.params import DEFAULT_GAINS
    from vestim.analysis.stability import Envelope, analyse_stability, load_envelope, report_text

    vehicle_file = default_vehicle_file() if vehicle_path is None else load_vehicle_file(vehicle_path)
    gains = parse_gains(gains_text, vehicle_file.gains or DEFAULT_GAINS)
    envelope = Envelope() if envelope_path is None else load_envelope(envelope_path)
    report = analyse_stability(vehicle_file.vehicle, gains, envelope, trials=trials, region=plot_path is not None or json_path is not None)
    if json_path is not None:
        write_json(json_path, report.to_json())
    if plot_path is not None:
        from vestim.plots import plot_stability_region

        plot_stability_region(report.certified_region, envelope, plot_path)
    return report_text(report)


def parse_initial(text: str | None):
    """``"vx,vy,r"`` as three floats, or None."""
    from vestim.errors import InputError

    if text is None:
        return None
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(map(math.isfinite, values)):
        raise InputError(f"--init must be three numbers vx,vy,r (m/s, m/s, rad/s), got {text!r}")
    return values


def default_estimate_path(log_path: Path) -> Path:
    """``LOG`` stem + ``_estimate.csv``, next to the log."""
    log_path = Path(log_path)
    name = log_path.name if log_path.is_dir() else log_path.stem
    return log_path.parent / f"{name}_estimate.csv"


def estimate_and_write(
    log_path: Path,
    vehicle_path: Path,
    out_path: Path | None = None,
    columns_path: Path | None = None,
    initial_text: str | None = None,
    metrics_path: Path | None = None,
    max_missing: float | None = None,
    observer: str = "smo",
    sensors_spec: str | None = None,
) -> str:
    """Read a log, estimate its state with the SMO, write the estimate (and metrics); return a summary."""
    from vestim.errors import InputError
    from vestim.pipeline.log_estimate import estimate
    from vestim.io.logs import MAX_MISSING, load_column_map, read_log

    vehicle_file = load_vehicle_file(vehicle_path)
    column_map = None if columns_path is None else load_column_map(columns_path)
    initial = parse_initial(initial_text)
    out_path = default_estimate_path(log_path) if out_path is None else Path(out_path)
    if out_path.suffix.lower() not in (".csv", ".parquet"):
        raise InputError(f"{out_path}: the estimate is written as .csv or .parquet")
    log = read_log(log_path, column_map, vehicle=vehicle_file.vehicle)
    if sensors_spec is not None:  # a "what if" on a recorded log: its signals through a sensor model
        from vestim.io.logs import Log
        from vestim.simulation.sensors import load_sensors

        log = Log(columns=load_sensors(sensors_spec).apply(log.columns), source=log.source)
    started = time.perf_counter()
    outcome = estimate(log, vehicle_file.vehicle, vehicle_file.gains, initial, MAX_MISSING if max_missing is None else max_missing, observer)
    elapsed = time.perf_counter() - started
    write_table(out_path, outcome.result.to_arrow())
    held = int(np.count_nonzero(outcome.result.status != "ok"))
    lines = [f"{log_path}: {len(log)} samples estimated in {elapsed:.2f} s ({1e9 * elapsed / len(log):.0f} ns/sample); {held} samples held or flagged (status column); estimate in {out_path}"]
    if outcome.metrics is not None:
        rmse, worst = outcome.metrics["rmse"], outcome.metrics["max_abs_error"]
        units = {"vx": "m/s", "vy": "m/s", "beta": "rad"}
        lines.append("against the reference: " + "; ".join(f"{k} RMSE {rmse[k]:.4g} {units[k]}, max {worst[k]:.4g} {units[k]}" for k in rmse))
        if metrics_path is not None:
            write_json(metrics_path, outcome.metrics)
            lines.append(f"metrics in {metrics_path}")
    elif metrics_path is not None:
        lines.append(f"no reference vx/vy in the log: {metrics_path} not written")
    return "\n".join(lines)


def compare_and_write(
    source: str,
    vehicle_path: Path | None = None,
    sensors_spec: str | None = None,
    out_dir: Path | None = None,
    columns_path: Path | None = None,
    dt: float = 1e-4,
    initial_text: str | None = None,
) -> str:
    """Run every estimator on a scenario or a log; write comparison.csv/.md and figures; return the table."""
    from vestim.analysis.compare import log_data, plot_comparison, run_comparison, scenario_data
    from vestim.io.logs import load_column_map, read_log
    from vestim.physics.params import DEFAULT_GAINS
    from vestim.simulation.scenarios import SCENARIOS
    from vestim.simulation.sensors import load_sensors

    sensors = None if sensors_spec is None else load_sensors(sensors_spec)
    initial = "log" if initial_text in (None, "log") else ("scenario" if initial_text == "scenario" else parse_initial(initial_text))
    if source in SCENARIOS or source.endswith(".toml"):
        scenario = get_scenario(source)
        vehicle_file, gains = _vehicle_and_gains(scenario, vehicle_path)
        data = scenario_data(scenario, vehicle_file.vehicle, gains, sensors, dt=dt, initial=initial)
        name = scenario.name + ("" if sensors is None else f"-{sensors.name}")
    else:
        if vehicle_path is None:
            from vestim.errors import InputError

            raise InputError(f"'{source}' is not a scenario ({', '.join(SCENARIOS)}); comparing on a log needs --vehicle")
        vehicle_file = load_vehicle_file(vehicle_path)
        column_map = None if columns_path is None else load_column_map(columns_path)
        log = read_log(source, column_map, vehicle=vehicle_file.vehicle)
        data = log_data(log, vehicle_file.vehicle, vehicle_file.gains or DEFAULT_GAINS, sensors, initial=initial)
        name = Path(source).stem
    comparison = run_comparison(data)
    out_dir = RUNS_DIR / f"compare-{name}" if out_dir is None else Path(out_dir)
    write_table(out_dir / "comparison.csv", comparison.to_pandas())
    write_text(out_dir / "comparison.md", comparison.to_markdown())
    plot_comparison(comparison, out_dir)
    return f"{data.label}: errors over t >= {data.t_from:g} s\n{comparison.to_markdown()}files in {out_dir}"


def sweep_and_write(
    scenario_name: str,
    runs: int,
    spread_path: Path | None = None,
    seed: int = 0,
    workers: int = 2,
    scheduler: str | None = None,
    out_dir: Path | None = None,
    resume: bool = False,
    vehicle_path: Path | None = None,
    dt: float | None = None,
    observer: str = "smo",
    progress=None,
) -> str:
    """Run a Monte Carlo sweep; return a summary with the worst runs and how to replay them."""
    from vestim.simulation.scenarios import get_scenario
    from vestim.analysis.sweep import SWEEP_STEP, load_spread, run_sweep

    scenario = get_scenario(scenario_name)
    spread = None if spread_path is None else load_spread(spread_path)
    vehicle_file, gains = _vehicle_and_gains(scenario, vehicle_path)
    out_dir = RUNS_DIR / f"sweep-{scenario.name}" if out_dir is None else Path(out_dir)
    result = run_sweep(
        scenario.name, runs, out_dir, vehicle_file.vehicle, gains, spread, seed, workers, scheduler, resume,
        SWEEP_STEP if dt is None else dt, observer, progress,
    )  # fmt: skip
    summary = result.summary
    p = summary["percentiles"]
    lines = [
        f"{scenario.name}: {summary['runs']} runs ({result.computed} computed now, {summary['failed']} failed) in {result.wall_time:.1f} s"
        + (f" ({result.computed / result.wall_time:.2f} runs/s)" if result.computed else ""),
        "RMSE percentiles 50/90/99: " + "; ".join(
            f"{state} {p[f'rmse_{state}']['p50']:.4g} / {p[f'rmse_{state}']['p90']:.4g} / {p[f'rmse_{state}']['p99']:.4g}"
            for state in ("vx", "vy", "yaw_rate") if p[f"rmse_{state}"]["p50"] is not None
        ),
        "worst runs (vy RMSE), replay one with the command shown:",
    ]
    spread_arg = "" if spread_path is None else f" --spread {spread_path}"
    for worst in summary["worst_runs"]:
        lines.append(f"  run {worst['run']}: vy RMSE {worst['rmse_vy']:.4g} m/s  ->  vestim run {scenario.name}{spread_arg} --seed {worst['seed']}")
    lines.append(f"files in {out_dir}")
    return "\n".join(lines)


def replay_and_write(scenario_name: str, seed: int, spread_path: Path | None, out_dir: Path | None, vehicle_path: Path | None, dt: float | None, plots: bool, observer: str) -> str:
    """One sweep run again, alone (`vestim run SCENARIO --spread FILE --seed S`): its files and errors."""
    from vestim.simulation.scenarios import get_scenario
    from vestim.simulation.loop import SimulationResult
    from vestim.analysis.sweep import SWEEP_STEP, default_spread, load_spread, setup_run, simulate_run

    scenario = get_scenario(scenario_name)
    spread = default_spread() if spread_path is None else load_spread(spread_path)
    vehicle_file, gains = _vehicle_and_gains(scenario, vehicle_path)
    dt = SWEEP_STEP if dt is None else dt
    setup = setup_run(scenario, vehicle_file.vehicle, spread, seed)
    columns = simulate_run(scenario, vehicle_file.vehicle, gains, setup, dt, observer)
    result = SimulationResult(scenario=scenario.name, columns=columns, dt=dt, observer_rate=1000.0, wall_time=0.0, estimator=observer)
    metrics = result.metrics()
    metrics.update(scenario=scenario.name, seed=seed, spread=spread.source, draws=setup.draws, observer=observer, dt=dt)
    out_dir = RUNS_DIR / f"{scenario.name}-seed{seed}" if out_dir is None else Path(out_dir)
    write_table(out_dir / "timeseries.csv", result.to_pandas())
    write_json(out_dir / "metrics.json", metrics)
    if plots:
        result.plot(out_dir)
    rmse = metrics["rmse"]
    return f"{scenario.name} seed {seed}: RMSE vx {rmse['vx']:.4g} m/s, vy {rmse['vy']:.4g} m/s, yaw rate {rmse['yaw_rate']:.4g} rad/s; files in {out_dir}"


def fit_tyre_and_write(log_path: Path, vehicle_path: Path, out_path: Path | None, plot_path: Path | None, columns_path: Path | None, until: float | None) -> str:
    """Fit the lateral tyre curves of a drive; write the fitted vehicle file and the figure."""
    from vestim.analysis.identify import fit_tyres, plot_fit, vehicle_to_toml
    from vestim.io.logs import load_column_map, read_log

    vehicle_file = load_vehicle_file(vehicle_path)
    log = read_log(log_path, None if columns_path is None else load_column_map(columns_path), vehicle=vehicle_file.vehicle)
    fit = fit_tyres(log, vehicle_file.vehicle, until)
    out_path = Path(log_path).parent / f"{Path(log_path).stem}_fitted.toml" if out_path is None else Path(out_path)
    header = f"# vestim fit-tyre {log_path} (t < {fit.until:g} s), from {vehicle_path}\n" + "".join(f"# {line}\n" for line in fit.summary().splitlines())
    write_text(out_path, vehicle_to_toml(fit.vehicle, vehicle_file.gains, header))
    if plot_path is not None:
        plot_fit(fit, plot_path)
    return fit.summary() + f"\nfitted vehicle in {out_path}"


def validate_and_write(log_path: Path, vehicle_path: Path, split: float, out_dir: Path | None, columns_path: Path | None) -> str:
    """The fit-then-evaluate protocol on a drive; writes the table, the fitted vehicle and figures."""
    from vestim.analysis.identify import plot_fit, vehicle_to_toml
    from vestim.io.logs import load_column_map, read_log
    from vestim.physics.params import DEFAULT_GAINS
    from vestim.analysis.validation import plot_validation, validate

    started = time.perf_counter()
    vehicle_file = load_vehicle_file(vehicle_path)
    log = read_log(log_path, None if columns_path is None else load_column_map(columns_path), vehicle=vehicle_file.vehicle)
    result = validate(log, vehicle_file.vehicle, vehicle_file.gains or DEFAULT_GAINS, split)
    out_dir = RUNS_DIR / f"validate-{Path(log_path).stem}" if out_dir is None else Path(out_dir)
    import pandas as pd

    write_table(out_dir / "validation.csv", pd.DataFrame(result.rows))
    write_text(out_dir / "validation.md", result.to_markdown())
    write_text(out_dir / "fitted_vehicle.toml", vehicle_to_toml(result.fit.vehicle, vehicle_file.gains, "".join(f"# {line}\n" for line in result.fit.summary().splitlines())))
    plot_fit(result.fit, out_dir / "tyre_fit.png")
    plot_validation(result, out_dir / "sideslip.png")
    linear = result.linear_tuning
    return (
        f"{log_path}: fitted on t < {split:g} s, scored on t >= {split:g} s\n{result.fit.summary()}\n"
        f"linear_kf noise chosen on the fit part: process {linear.process}, ay {linear.measurement[1]}\n"
        f"{result.to_markdown()}{time.perf_counter() - started:.1f} s; files in {out_dir}"
    )


def reliability_and_write(out_dir: Path | None = None, names=None, vehicle_path: Path | None = None, dt: float | None = None, progress=None) -> str:
    """Run the fault and edge-scenario study; write reliability.csv and reliability.md; return the table."""
    import pandas as pd

    from vestim.analysis.reliability import STUDY_STEP, TABLE_COLUMNS, run_study, to_markdown

    vehicle = None if vehicle_path is None else load_vehicle_file(vehicle_path).vehicle
    rows = run_study(names, vehicle, STUDY_STEP if dt is None else dt, progress)
    out_dir = RUNS_DIR / "reliability" if out_dir is None else Path(out_dir)
    table = to_markdown(rows)
    write_table(out_dir / "reliability.csv", pd.DataFrame(rows, columns=list(TABLE_COLUMNS)))
    write_text(out_dir / "reliability.md", table)
    return f"{table}files in {out_dir}"

