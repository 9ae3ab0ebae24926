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
