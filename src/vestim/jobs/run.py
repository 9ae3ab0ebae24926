"""`vestim run`: simulate a scenario, estimate, write the time series, the metrics and the figures."""

from __future__ import annotations

import contextlib
import dataclasses
import time
from pathlib import Path

from vestim.analysis.spread import default_spread, setup_run
from vestim.analysis.sweep import SWEEP_STEP, simulate_run
from vestim.constants import PAPER_STEP
from vestim.errors import InputError
from vestim.estimators import get
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.io.files import write_json, write_table
from vestim.io.manifest import JOB_RUN
from vestim.estimators.offsets import OFFSETS_OFF
from vestim.jobs.common import RUNS_DIR, friction_choice, json_safe, offset_tracking, output_set, record_output, vehicle_and_gains
from vestim.layout import OFFSET_COLUMNS
from vestim.physics.offsets import OFFSET_CHANNELS
from vestim.jobs.warm_start import WriterHeadStart
from vestim.estimators.friction import FRICTION_ESTIMATE_MODE
from vestim.pipeline.steps import estimate_scenario, with_estimates, with_told_friction
from vestim.plots import plot_simulation
from vestim.simulation.loop import LOOP_ESTIMATOR, SimulationResult, run_scenario
from vestim.simulation.scenario_files import get_scenario


#: The files of a run's output folder the manifest lists: role -> name.
RUN_FILES = {"timeseries": "timeseries.csv", "metrics": "metrics.json"}


def replace_estimates(result: SimulationResult, scenario, vehicle, estimator, gains=None, sensors=None, friction=None, offsets=None, tuning=None) -> SimulationResult:
    """The run's estimates made again on its recorded 1 kHz sensors: by ``estimator``, through ``sensors``.

    With a sensor model the faulty signals are added as ``<signal>_measured`` columns; with
    ``friction`` (a FrictionAdaptation) the estimator estimates the friction; with ``offsets``
    (an OffsetTracking) the sensor offsets are estimated and removed first; ``tuning`` (a
    KalmanTuning, the vehicle file's) is the Kalman filters' settings.
    """
    options = estimator.pick_options(gains, tuning)
    estimate, sensed = estimate_scenario(estimator, scenario, vehicle, result.columns, sensors, options, friction=friction, offsets=offsets)
    columns = with_estimates(result.columns, estimate, None if sensors is None else sensed)
    return dataclasses.replace(result, columns=columns, estimator=estimator.name)


def run_and_write(
    scenario_name: str,
    out_dir: Path | None = None,
    vehicle_path: Path | None = None,
    dt: float | None = None,
    observer_rate: float | None = None,
    plots: bool = True,
    make_progress=None,
    observer: str = SMO_NAME,
    sensors=None,
    report: bool = False,
    command: str | None = None,
    friction: str | None = None,
    offsets: str = OFFSETS_OFF,
) -> str:
    """Run a scenario and write ``timeseries.csv``, ``metrics.json``, figures and the manifest into ``out_dir``.

    ``observer`` is a registered estimator's name; ``sensors`` a
    :class:`~vestim.simulation.sensors.SensorModel` for the estimator's inputs (None: ideal
    sensors at the plant step); ``report`` adds ``report.html``; ``command`` is the command
    line the manifest records; ``friction`` is ``known`` or ``estimate`` (default: the scenario's); ``offsets`` ``off`` or ``estimate``.  Everything is validated before anything is written; each
    file is written atomically.  Returns a short summary (errors, where the files are).
    """
    started = time.perf_counter()
    estimator = get(observer, "estimator")
    scenario = get_scenario(scenario_name)
    vehicle_file, gains = vehicle_and_gains(scenario, vehicle_path)
    mode, adaptation = friction_choice(friction, scenario, vehicle_file, estimator)
    tracking = offset_tracking(offsets, vehicle_file)
    if (adaptation is not None or tracking is not None) and observer_rate is not None:
        raise InputError("--observer-rate sets the in-loop observer's rate; with the friction or the offsets estimated the estimator runs on the 1 kHz sensors")
    dt = scenario.check_plant_step(PAPER_STEP if dt is None else dt)
    out_dir = RUNS_DIR / scenario.name if out_dir is None else Path(out_dir)

    bar, progress = (None, None) if make_progress is None else make_progress(int(round(scenario.duration / dt)))
    head_start = WriterHeadStart(scenario, dt, plots)

    def progress_and_head_start(fraction):
        head_start.start()  # after the first chunk: see vestim.jobs.warm_start
        if progress is not None:
            progress(fraction)

    with contextlib.nullcontext() if bar is None else bar:
        result = run_scenario(scenario, vehicle_file.vehicle, gains, dt=dt, observer_rate=observer_rate, progress=progress_and_head_start)
    wheel_pixels = head_start.wheel_pixels(result)  # joins the thread: matplotlib is then used by this one only
    result.check_finite_truth()  # a diverged plant: one line, nothing written

    if estimator.name != LOOP_ESTIMATOR or sensors is not None or adaptation is not None or tracking is not None:
        result = replace_estimates(result, scenario, vehicle_file.vehicle, estimator, gains, sensors, adaptation, tracking, vehicle_file.filter_tuning)
    else:
        result = dataclasses.replace(result, columns=with_told_friction(result.columns, scenario))
    metrics = result.metrics()
    metrics.update(observer=estimator.name, sensors=None if sensors is None else sensors.name, scenario=scenario.name, dt=dt, observer_rate=observer_rate)
    metrics["friction"] = dict(mode=mode, **metrics.get("friction", {}))
    metrics["offsets"] = offset_metrics(offsets, result.columns, sensors)
    metrics["simulation_wall_time"] = result.wall_time
    metrics = json_safe(metrics)
    settings = dict(scenario=scenario.name, observer=estimator.name, sensors=None if sensors is None else sensors.name, dt=dt, observer_rate=observer_rate,
                    friction=mode, offsets=offsets)  # fmt: skip
    with output_set(out_dir):
        write_table(out_dir / "timeseries.csv", result.to_pandas())
        write_json(out_dir / "metrics.json", metrics)
        if plots:
            plot_simulation(result, out_dir, wheel_pixels)
        reported = record_output(out_dir, JOB_RUN, RUN_FILES, vehicle_file, gains, settings, command=command, report=report)
    elapsed = time.perf_counter() - started
    rmse, worst = metrics["rmse"], metrics["max_abs_error"]
    return (
        f"{scenario.name}: RMSE (t >= {metrics['t_from']:g} s) vx {_number(rmse['vx'])} m/s, vy {_number(rmse['vy'])} m/s, "
        f"yaw rate {_number(rmse['yaw_rate'])} rad/s; max |error| vx {_number(worst['vx'])} m/s, vy {_number(worst['vy'])} m/s, "
        f"yaw rate {_number(worst['yaw_rate'])} rad/s; {friction_phrase(metrics['friction'])}{offsets_phrase(metrics['offsets'])}; {elapsed:.1f} s; files in {out_dir}{reported}"
    )


def _number(value, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits, or ``not finite`` for the None of a non-finite error (:func:`~vestim.jobs.common.json_safe`)."""
    return "not finite" if value is None else f"{value:.{digits}g}"


def offset_metrics(mode: str, columns: dict, sensors=None) -> dict:
    """What metrics.json says of the sensor offsets: the mode; estimated, the offsets at the end and the sensor model's biases (the truth)."""
    if OFFSET_COLUMNS[0] not in columns:
        return {"mode": mode}
    end = [float(columns[column][-1]) for column in OFFSET_COLUMNS]
    truth = [float((sensors.bias if sensors is not None else {}).get(channel, 0.0)) for channel in OFFSET_CHANNELS]
    return {"mode": mode, "channels": list(OFFSET_CHANNELS), "end": end, "truth": truth}


def offsets_phrase(offsets: dict) -> str:
    """``""`` unless the offsets were estimated, else ``; offsets at the end ax ... (true ...)``."""
    if "end" not in offsets:
        return ""
    units = {"ax": "m/s^2", "ay": "m/s^2", "yaw_rate": "rad/s", "steer": "rad"}
    parts = [f"{channel} {end:.3g} {units[channel]} (true {true:.3g})" for channel, end, true in zip(offsets["channels"], offsets["end"], offsets["truth"])]
    return "; sensor offsets at the end: " + ", ".join(parts)


def friction_phrase(friction: dict) -> str:
    """``friction known`` or ``friction estimated, RMSE 0.004, at the end 0.5`` (against the road's, every wheel)."""
    if "rmse" not in friction:
        return f"friction {friction['mode']}"
    verb = "estimated" if friction["mode"] == FRICTION_ESTIMATE_MODE else "known"
    return f"friction {verb}: error RMSE {friction['rmse']:.3g}, at the end mu_hat {max(friction['end']):.3g}"


def replay_and_write(
    scenario_name: str, seed: int, spread=None, out_dir: Path | None = None, vehicle_path: Path | None = None,
    dt: float | None = None, plots: bool = True, observer: str = SMO_NAME, report: bool = False, command: str | None = None,
    friction: str | None = None,
) -> str:  # fmt: skip
    """One sweep run again, alone: its files and errors (``spread``: a :class:`~vestim.analysis.spread.Spread`, default the default spread)."""
    estimator = get(observer, "estimator")
    scenario = get_scenario(scenario_name)
    spread = default_spread() if spread is None else spread
    vehicle_file, gains = vehicle_and_gains(scenario, vehicle_path)
    mode, adaptation = friction_choice(friction, scenario, vehicle_file, estimator)
    dt = SWEEP_STEP if dt is None else dt
    setup = setup_run(scenario, vehicle_file.vehicle, spread, seed)
    dt = scenario.check_plant_step(dt)
    columns = simulate_run(scenario, vehicle_file.vehicle, gains, setup, dt, estimator.name, adaptation, vehicle_file.filter_tuning)
    result = SimulationResult(scenario=scenario.name, columns=columns, dt=dt, observer_rate=1000.0, wall_time=0.0, estimator=estimator.name)
    result.check_finite_truth()
    metrics = result.metrics()
    metrics.update(scenario=scenario.name, seed=seed, spread=spread.source, draws=setup.draws, observer=estimator.name, dt=dt)
    metrics["friction"] = dict(mode=mode, **metrics.get("friction", {}))
    metrics = json_safe(metrics)
    out_dir = RUNS_DIR / f"{scenario.name}-seed{seed}" if out_dir is None else Path(out_dir)
    settings = dict(scenario=scenario.name, observer=estimator.name, seed=seed, spread=spread.source, dt=dt, friction=mode)
    with output_set(out_dir):
        write_table(out_dir / "timeseries.csv", result.to_pandas())
        write_json(out_dir / "metrics.json", metrics)
        if plots:
            result.plot(out_dir)
        reported = record_output(out_dir, JOB_RUN, RUN_FILES, vehicle_file, gains, settings, command=command, report=report)
    rmse = metrics["rmse"]
    return (
        f"{scenario.name} seed {seed}: RMSE vx {_number(rmse['vx'], 4)} m/s, vy {_number(rmse['vy'], 4)} m/s, yaw rate {_number(rmse['yaw_rate'], 4)} rad/s; "
        f"files in {out_dir}{reported}"
    )


__all__ = ["run_and_write", "replay_and_write"]
