"""Every estimator on the same data: `vestim compare`.

The data are a scenario (the truth plant, its sensors recorded at 1 kHz, optionally with a
sensor model) or a recorded log with a reference vx, vy.  Every estimator gets the same
measurement rows, the same vehicle (the scenario's observer vehicle) and, by default, the
same initial state: the one the log itself gives (vx from the wheel speeds, vy = 0, the
measured yaw rate), as `vestim estimate` starts; ``initial="scenario"`` starts all from the
scenario's observer state (for `paper`: the paper's -20% vx error).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from vestim.errors import InputError
from vestim.estimators import ESTIMATORS
from vestim.estimators.base import MEASUREMENT_SIZE
from vestim.estimators.references import open_loop_reference, wheel_speed_reference, zero_vy_reference
from vestim.pipeline.metrics import CONVERGENCE_BAND, convergence_time
from vestim.physics.params import ObserverGains, Vehicle

#: Columns of comparison.csv, in order.
TABLE_COLUMNS = ("estimator", "rmse_vx", "rmse_vy", "rmse_yaw_rate", "max_abs_vx", "max_abs_vy", "convergence_time_vx", "ns_per_sample")
#: Start of the error window of a scenario [s].
SCENARIO_T_FROM = 2.0
#: Samples of the warm-up call before timing an estimator (loads its compiled code).
WARM_UP_SAMPLES = 50


@dataclass(frozen=True)
class ComparisonData:
    """What every estimator sees, and the truth to score them against."""

    label: str  # scenario name or log path
    times: np.ndarray  # s
    measurements: np.ndarray  # (n, MEASUREMENT_SIZE), sensor values (noisy if a sensor model was applied)
    truth: dict  # "vx", "vy", "yaw_rate" -> arrays (yaw_rate may be the measured one for logs)
    vehicle: Vehicle  # the estimators' vehicle
    gains: ObserverGains  # the SMO's gains
    t_from: float  # errors over t >= t_from
    initial: np.ndarray | None  # common initial state, None: each from the first sample


@dataclass(frozen=True)
class Comparison:
    """The table rows and every estimator's estimate."""

    data: ComparisonData
    rows: list  # dicts keyed by TABLE_COLUMNS
    estimates: dict  # name -> EstimateResult

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(TABLE_COLUMNS))

    def to_markdown(self) -> str:
        """The table as GitHub markdown (blank where a metric does not apply)."""
        header = "| " + " | ".join(TABLE_COLUMNS) + " |"
        lines = [header, "|" + "---|" * len(TABLE_COLUMNS)]
        for row in self.rows:
            cells = []
            for column in TABLE_COLUMNS:
                value = row[column]
                if column == "estimator":
                    cells.append(f"`{value}`")
                elif value is None or (isinstance(value, float) and not np.isfinite(value)):
                    cells.append("")
                elif column == "ns_per_sample":
                    cells.append(f"{value:.0f}")
                else:
                    cells.append(f"{value:.4g}")
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


def _timed(function, *args, **kwargs):
    started = time.perf_counter()
    result = function(*args, **kwargs)
    return result, time.perf_counter() - started


def run_comparison(data: ComparisonData) -> Comparison:
    """Run every estimator (smo, ekf, ukf, the references) on ``data`` and score it."""
    count = data.times.size
    window = data.times >= data.t_from
    if not np.any(window):
        raise InputError(f"{data.label}: no samples at t >= {data.t_from:g} s to score")
    estimates, elapsed = {}, {}
    for name, run in ESTIMATORS.items():
        extra = {"gains": data.gains} if name == "smo" else {}
        run(data.vehicle, data.times[:WARM_UP_SAMPLES], data.measurements[:WARM_UP_SAMPLES], initial=data.initial, **extra)
        estimates[name], elapsed[name] = _timed(run, data.vehicle, data.times, data.measurements, initial=data.initial, **extra)
    references = {
        "wheel_speed_vx": lambda: wheel_speed_reference(data.vehicle, data.times, data.measurements),
        "zero_vy": lambda: zero_vy_reference(data.vehicle, data.times, data.measurements),
        "open_loop": lambda: open_loop_reference(data.vehicle, data.times, data.measurements, data.initial),
    }
    for name, make in references.items():
        make()
        estimates[name], elapsed[name] = _timed(make)
    rows = []
    for name, estimate in estimates.items():
        errors = {state: getattr(estimate, state) - data.truth[state] for state in ("vx", "vy", "yaw_rate")}
        row = {"estimator": name}
        for state in ("vx", "vy", "yaw_rate"):
            row[f"rmse_{state}"] = float(np.sqrt(np.mean(errors[state][window] ** 2)))
        row["max_abs_vx"] = float(np.max(np.abs(errors["vx"][window])))
        row["max_abs_vy"] = float(np.max(np.abs(errors["vy"][window])))
        settled = convergence_time(data.times, errors["vx"], CONVERGENCE_BAND["vx"])
        row["convergence_time_vx"] = np.nan if settled is None else settled
        row["ns_per_sample"] = 1e9 * elapsed[name] / count
        if name == "wheel_speed_vx":  # a reference for vx only
            row.update(rmse_vy=np.nan, max_abs_vy=np.nan)
        if name == "zero_vy":  # a reference for vy only
            row.update(rmse_vx=np.nan, max_abs_vx=np.nan, convergence_time_vx=np.nan)
        rows.append(row)
    return Comparison(data=data, rows=rows, estimates=estimates)


def scenario_data(scenario, vehicle: Vehicle, gains: ObserverGains, sensors=None, dt: float = 1e-4, initial="log") -> ComparisonData:
    """The truth of ``scenario`` and its (optionally noisy) 1 kHz sensor rows."""
    from vestim.simulation.loop import run_scenario

    columns = run_scenario(scenario, vehicle, gains, dt=dt).columns
    sensed = columns if sensors is None else sensors.apply(columns)
    rows = measurement_rows_from_columns(sensed, scenario.observer_friction)
    start = _initial(initial, scenario.observer_initial)
    return ComparisonData(
        label=scenario.name + ("" if sensors is None else f" ({sensors.name} sensors)"),
        times=columns["t"],
        measurements=rows,
        truth={name: columns[name] for name in ("vx", "vy", "yaw_rate")},
        vehicle=scenario.observer_vehicle(vehicle),
        gains=gains,
        t_from=SCENARIO_T_FROM,
        initial=start,
    )


def log_data(log, vehicle: Vehicle, gains: ObserverGains, sensors=None, initial="log") -> ComparisonData:
    """A recorded log with a reference vx, vy (its measured yaw rate stands for the truth's)."""
    from vestim.pipeline.log_estimate import measurements_from_log
    from vestim.io.logs import check_consistency

    if "vx" not in log.columns or "vy" not in log.columns:
        raise InputError(f"{log.source}: comparing estimators needs a reference 'vx' and 'vy' in the log")
    columns = log.columns if sensors is None else sensors.apply(log.columns)
    from vestim.io.logs import Log

    noisy = Log(columns=columns, source=log.source)
    check_consistency(noisy, vehicle)
    rows, _ = measurements_from_log(noisy, vehicle)
    if initial == "scenario":
        raise InputError("--init scenario needs a scenario, not a log")
    return ComparisonData(
        label=log.source,
        times=log.columns["t"],
        measurements=rows,
        truth={"vx": log.columns["vx"], "vy": log.columns["vy"], "yaw_rate": log.columns["yaw_rate"]},
        vehicle=vehicle,
        gains=gains,
        t_from=float(log.columns["t"][0]),
        initial=_initial(initial, None),
    )


def _initial(initial, scenario_initial):
    from vestim.estimators.base import check_initial

    if initial is None or initial == "log":
        return None
    if initial == "scenario":
        return check_initial(scenario_initial)
    return check_initial(initial)


def measurement_rows_from_columns(columns: dict, friction: float = 1.0) -> np.ndarray:
    """Measurement rows from simulation columns (the friction known to the estimators scaled by ``friction``).

    Missing samples (NaN, e.g. from a sensor model's dropouts) are held as in
    :mod:`vestim.pipeline.log_estimate`: the last valid value, or the first one before it appears.
    """
    from vestim.estimators.base import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE
    from vestim.physics.model import WHEELS

    rows = np.empty((columns["t"].size, MEASUREMENT_SIZE))
    rows[:, M_AX] = columns["ax"]
    rows[:, M_AY] = columns["ay"]
    rows[:, M_YAW_RATE] = columns["yaw_rate"]
    rows[:, M_STEER] = columns["steer"]
    for index, wheel in enumerate(WHEELS):
        rows[:, M_OMEGA + index] = columns[f"omega_{wheel}"]
        rows[:, M_MU + index] = friction * columns[f"mu_{wheel}"]
    if not np.isfinite(rows).all():
        from vestim.pipeline.log_estimate import _held

        for column in range(MEASUREMENT_SIZE):
            if not np.isfinite(rows[:, column]).all():
                if not np.isfinite(rows[:, column]).any():
                    raise InputError(f"measurement column {column} has no valid sample")
                rows[:, column] = _held(rows[:, column])
    return rows


def plot_comparison(comparison: Comparison, directory) -> list:
    """``estimates.png`` (every estimate against the truth) and ``errors.png``."""
    from pathlib import Path

    from vestim.plots import MAX_POINTS, _pyplot, _save

    plt = _pyplot()
    directory = Path(directory)
    data = comparison.data
    stride = max(1, data.times.size // MAX_POINTS)
    t = data.times[::stride]
    styles = {"smo": "-", "ekf": "--", "ukf": "-.", "wheel_speed_vx": ":", "zero_vy": ":", "open_loop": ":"}
    shown = {"vx": ("smo", "ekf", "ukf", "wheel_speed_vx", "open_loop"), "vy": ("smo", "ekf", "ukf", "zero_vy", "open_loop"), "yaw_rate": ("smo", "ekf", "ukf")}
    labels = {"vx": "vx [m/s]", "vy": "vy [m/s]", "yaw_rate": "yaw rate [rad/s]"}
    paths = []
    for kind in ("estimates", "errors"):
        figure, axes = plt.subplots(3, 1, figsize=(10.0, 8.0), sharex=True)
        for axis, state in zip(axes, ("vx", "vy", "yaw_rate")):
            truth = data.truth[state][::stride]
            if kind == "estimates":
                axis.plot(t, truth, color="k", lw=1.8, label="truth")
            for name in shown[state]:
                values = getattr(comparison.estimates[name], state)[::stride]
                axis.plot(t, values if kind == "estimates" else values - truth, ls=styles[name], lw=1.1, label=name)
            axis.set_ylabel(labels[state] if kind == "estimates" else f"error {labels[state]}")
            axis.grid(True, alpha=0.3)
            if kind == "errors":
                settled = np.abs(np.concatenate([getattr(comparison.estimates[n], state)[data.times >= data.t_from] - data.truth[state][data.times >= data.t_from] for n in shown[state] if n != "open_loop"]))
                if settled.size and np.isfinite(settled).all() and settled.max() > 0:
                    axis.set_ylim(-1.2 * settled.max(), 1.2 * settled.max())
        axes[0].legend(loc="best", fontsize=8, ncol=3)
        axes[-1].set_xlabel("time [s]")
        figure.suptitle(f"{data.label}: {'estimates against the truth' if kind == 'estimates' else f'errors (axes scaled to t >= {data.t_from:g} s, open loop off the scale)'}")
        figure.tight_layout()
        paths.append(_save(figure, directory / f"{kind}.png"))
    return paths
