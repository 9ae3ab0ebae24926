"""Whole jobs behind the CLI subcommands: run, measure, write the files."""

from __future__ import annotations

import time
from pathlib import Path

from vestim.io import write_json, write_table
from vestim.params import default_vehicle_file, load_vehicle_file
from vestim.scenarios import get_scenario
from vestim.simulation import PAPER_STEP, run_scenario

#: Default parent folder of `vestim run` outputs.
RUNS_DIR = Path("runs")


def run_and_write(
    scenario_name: str,
    out_dir: Path | None = None,
    vehicle_path: Path | None = None,
    dt: float | None = None,
    observer_rate: float | None = None,
    plots: bool = True,
    make_progress=None,
) -> str:
    """Run a scenario and write ``timeseries.csv``, ``metrics.json`` and figures into ``out_dir``.

    Everything is validated before anything is written; each file is written atomically.

    Returns
    -------
    str
        A short human-readable summary (errors and where the files are).
    """
    started = time.perf_counter()
    scenario = get_scenario(scenario_name)
    vehicle_file = default_vehicle_file() if vehicle_path is None else load_vehicle_file(vehicle_path)
    gains = vehicle_file.gains if vehicle_path is not None and vehicle_file.gains is not None else scenario.gains
    dt = PAPER_STEP if dt is None else dt
    out_dir = RUNS_DIR / scenario.name if out_dir is None else Path(out_dir)

    bar, progress = (None, None) if make_progress is None else make_progress(int(round(scenario.duration / dt)))
    if bar is not None:
        with bar:
            result = run_scenario(scenario, vehicle_file.vehicle, gains, dt=dt, observer_rate=observer_rate, progress=progress)
    else:
        result = run_scenario(scenario, vehicle_file.vehicle, gains, dt=dt, observer_rate=observer_rate)

    metrics = result.metrics()
    metrics["scenario"] = scenario.name
    metrics["dt"] = dt
    metrics["observer_rate"] = observer_rate
    metrics["simulation_wall_time"] = result.wall_time
    write_table(out_dir / "timeseries.csv", result.to_pandas())
    write_json(out_dir / "metrics.json", metrics)
    if plots:
        result.plot(out_dir)
    elapsed = time.perf_counter() - started
    rmse, worst = metrics["rmse"], metrics["max_abs_error"]
    return (
        f"{scenario.name}: RMSE (t >= {metrics['t_from']:g} s) vx {rmse['vx']:.3g} m/s, vy {rmse['vy']:.3g} m/s, "
        f"yaw rate {rmse['yaw_rate']:.3g} rad/s; max |error| vx {worst['vx']:.3g} m/s, vy {worst['vy']:.3g} m/s, "
        f"yaw rate {worst['yaw_rate']:.3g} rad/s; {elapsed:.1f} s; files in {out_dir}"
    )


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
    from vestim.params import DEFAULT_GAINS
    from vestim.stability import Envelope, analyse_stability, load_envelope, report_text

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
