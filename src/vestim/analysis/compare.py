"""Every estimator on the same data: `vestim compare`.

The data are a scenario (the truth plant, its sensors recorded at 1 kHz, optionally with a
sensor model) or a recorded log with a reference vx, vy.  Every estimator gets the same
measurement rows, the same vehicle (the scenario's observer vehicle) and, by default, the
same initial state: the one the log itself gives (vx from the wheel speeds, vy = 0, the
measured yaw rate), as `vestim estimate` starts; ``initial="scenario"`` starts all from the
scenario's observer state (for `paper`: the paper's -20% vx error).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from vestim.constants import COARSE_STEP, SCORE_FROM
from vestim.errors import InputError, shown
from vestim.estimators import estimators, get
from vestim.estimators.base import check_initial
from vestim.estimators.friction import ESTIMATED_SUFFIX, FRICTION_ESTIMATE_MODE, FRICTION_KNOWN_MODE
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.io.logs import Log, check_consistency
from vestim.layout import ESTIMATE_FIELDS, STD_BETA, STD_VY, per_wheel
from vestim.analysis.calibration import interval_coverage, interval_width
from vestim.metrics import CONVERGENCE_BAND, convergence_time, max_abs, rmse
from vestim.physics.adaptation import DEFAULT_FRICTION, FrictionAdaptation
from vestim.physics.params import ObserverGains, Vehicle
from vestim.pipeline.rows import measurement_rows
from vestim.pipeline.sources import prefiltered_log
from vestim.pipeline.steps import scenario_rows, sense, simulate
from vestim.pipeline.tables import measurement_inputs, side_by_side
from vestim.plots import MAX_POINTS, pyplot, save_figure

#: Columns of comparison.csv, in order.
TABLE_COLUMNS = ("estimator", "friction", "rmse_vx", "rmse_vy", "rmse_yaw_rate", "max_abs_vx", "max_abs_vy", "convergence_time_vx", "coverage_vy", "coverage_beta",
                 "width_beta_deg", "ns_per_sample")  # fmt: skip
#: The roles of the estimators a comparison runs (:mod:`vestim.estimators.registry`).
COMPARED_ROLES = ("estimator", "reference")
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
    options: tuple  # estimator options the context gives (a vehicle file's [observer] gains ...): each estimator picks its type
    t_from: float  # errors over t >= t_from
    initial: np.ndarray | None  # common initial state, None: each from the first sample
    drive: dict = field(default_factory=dict)  # what drove a simulated car (torque_*, brake_*), for the side-by-side table; empty for a log
    friction: tuple = (FRICTION_KNOWN_MODE, FRICTION_ESTIMATE_MODE)  # the friction modes to run every estimator that adapts with
    adaptation: FrictionAdaptation = DEFAULT_FRICTION  # the settings of "estimate"


@dataclass(frozen=True)
class Comparison:
    """The table rows and every estimator's estimate."""

    data: ComparisonData
    rows: list  # dicts keyed by TABLE_COLUMNS
    estimates: dict  # name (``smo``, ``smo+mu`` with the friction estimated) -> EstimateResult

    def to_pandas(self):
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(TABLE_COLUMNS))

    def side_by_side(self):
        """Every estimate beside the truth and the inputs, one row per sample (:func:`vestim.pipeline.tables.side_by_side`)."""
        results = {name: (estimate, get(name.removesuffix(ESTIMATED_SUFFIX)).estimates) for name, estimate in self.estimates.items()}
        return side_by_side(self.data.times, self.data.truth, {**measurement_inputs(self.data.measurements), **self.data.drive}, results)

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
                elif column == "friction":
                    cells.append(value or "")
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


def _coverage(estimate, vy_error: np.ndarray, beta_error: np.ndarray, part: np.ndarray) -> dict:
    """The share [-] of the vy and sideslip errors on ``part`` inside their 95% intervals, the interval's mean width [deg]; NaN without a ``std``."""
    std = getattr(estimate, "std", None)
    if std is None or not np.any(part):
        return {"coverage_vy": np.nan, "coverage_beta": np.nan, "width_beta_deg": np.nan}
    return {"coverage_vy": interval_coverage(vy_error[part], std[part, STD_VY]), "coverage_beta": interval_coverage(beta_error[part], std[part, STD_BETA]),
            "width_beta_deg": math.degrees(interval_width(std[part, STD_BETA]))}  # fmt: skip


def _row(estimator, label: str, mode: str | None, estimate, data: ComparisonData, window: np.ndarray, seconds: float) -> dict:
    """One table row: errors of the states ``estimator`` estimates (NaN for the others; the yaw rate always)."""
    errors = {state: getattr(estimate, state) - data.truth[state] for state in ESTIMATE_FIELDS}
    scored = {state: window & np.isfinite(data.truth[state]) for state in ESTIMATE_FIELDS}  # a log's reference may miss samples
    row = {"estimator": label, "friction": mode}
    for state in ESTIMATE_FIELDS:
        row[f"rmse_{state}"] = rmse(errors[state][scored[state]]) if np.any(scored[state]) else np.nan
    row["max_abs_vx"] = max_abs(errors["vx"][scored["vx"]]) if np.any(scored["vx"]) else np.nan
    row["max_abs_vy"] = max_abs(errors["vy"][scored["vy"]]) if np.any(scored["vy"]) else np.nan
    settled = convergence_time(data.times, errors["vx"], CONVERGENCE_BAND["vx"])
    row["convergence_time_vx"] = np.nan if settled is None else settled
    row.update(_coverage(estimate, errors["vy"], np.arctan2(estimate.vy, estimate.vx) - np.arctan2(data.truth["vy"], data.truth["vx"]), scored["vy"] & scored["vx"]))
    row["ns_per_sample"] = 1e9 * seconds / data.times.size
    if "vy" not in estimator.estimates:
        row.update(rmse_vy=np.nan, max_abs_vy=np.nan)
    if "vx" not in estimator.estimates:
        row.update(rmse_vx=np.nan, max_abs_vx=np.nan, convergence_time_vx=np.nan)
    return row


def run_comparison(data: ComparisonData) -> Comparison:
    """Run every registered estimator and reference on ``data`` and score it."""
    window = data.times >= data.t_from
    if not np.any(window):
        raise InputError(f"{shown(data.label)}: no samples at t >= {data.t_from:g} s to score")
    estimates, rows = {}, []
    for estimator in estimators(*COMPARED_ROLES):
        options = estimator.pick_options(*data.options)
        modes = [mode for mode in data.friction if mode == FRICTION_KNOWN_MODE or estimator.adapts_friction] if estimator.uses_friction else [None]
        for mode in modes or [FRICTION_KNOWN_MODE]:
            settings = data.adaptation if mode == FRICTION_ESTIMATE_MODE else None
            label = estimator.name + (ESTIMATED_SUFFIX if settings is not None else "")
            estimator.run(data.vehicle, data.times[:WARM_UP_SAMPLES], data.measurements[:WARM_UP_SAMPLES], options, data.initial, settings)  # load its code
            estimates[label], seconds = _timed(estimator.run, data.vehicle, data.times, data.measurements, options, data.initial, settings)
            rows.append(_row(estimator, label, mode, estimates[label], data, window, seconds))
    return Comparison(data=data, rows=rows, estimates=estimates)


def scenario_data(scenario, vehicle: Vehicle, gains: ObserverGains | None = None, sensors=None, dt: float = COARSE_STEP, initial="log",
                  tuning=None) -> ComparisonData:  # fmt: skip
    """The truth of ``scenario`` and its (optionally noisy) 1 kHz sensor rows.

    ``gains`` (default: the scenario's) are the observer gains of the truth run and of every
    estimator that takes :class:`~vestim.physics.params.ObserverGains`; ``tuning`` (a
    KalmanTuning, default the filters' own) those of the Kalman filters.
    """
    gains = scenario.gains if gains is None else gains
    columns = simulate(scenario, vehicle, gains, dt=dt, observer=False)  # every estimator runs on the recorded sensors
    rows = scenario_rows(sense(columns, sensors), scenario.observer_friction, scenario.observer_told_friction)
    return ComparisonData(
        label=scenario.name + ("" if sensors is None else f" ({sensors.name} sensors)"),
        times=columns["t"],
        measurements=rows,
        truth={name: columns[name] for name in ESTIMATE_FIELDS},
        vehicle=scenario.observer_vehicle(vehicle),
        options=(gains,) if tuning is None else (gains, tuning),
        t_from=SCORE_FROM,
        initial=_initial(initial, scenario.observer_initial),
        drive={name: columns[name] for name in (*per_wheel("torque"), *per_wheel("brake"))},
    )


def log_data(log, vehicle: Vehicle, options: tuple = (), sensors=None, initial="log", checks: str = DEFAULT_CHECKS, prefilter=None) -> ComparisonData:
    """A recorded log with a reference vx, vy; the yaw rate is not scored (a log's yaw rate is the estimators' input, not a reference).

    ``options``: the estimator options the context gives (a vehicle file's :meth:`~vestim.physics.params.VehicleFile.options`).
    ``log`` as read: the estimators get its signals with the ``sensors``' noise, then through ``prefilter``.
    """
    if "vx" not in log.columns or "vy" not in log.columns:
        raise InputError(f"{shown(log.source)}: comparing estimators needs a reference 'vx' and 'vy' in the log")
    empty = next((name for name in ("vx", "vy") if not np.any(np.isfinite(log.columns[name]))), None)
    if empty is not None:
        raise InputError(f"{shown(log.source)}: comparing estimators needs a reference, and column '{empty}' has no finite value")
    if initial == "scenario":
        raise InputError("a log has no scenario initial state: start from the log or from a given state")
    noisy = prefiltered_log(Log(columns=sense(log.columns, sensors), source=log.source), prefilter)
    check_consistency(noisy, vehicle, checks)
    rows, _ = measurement_rows(noisy.columns, noisy.source, nominal_mu=vehicle.nominal_mu)
    return ComparisonData(
        label=log.source,
        times=log.columns["t"],
        measurements=rows,
        truth={"vx": log.columns["vx"], "vy": log.columns["vy"], "yaw_rate": np.full(len(log), np.nan)},  # no yaw-rate reference: not scored
        vehicle=vehicle,
        options=tuple(options),
        t_from=float(log.columns["t"][0]),
        initial=_initial(initial, None),
    )


def _initial(initial, scenario_initial):
    if initial is None or (isinstance(initial, str) and initial == "log"):
        return None
    if isinstance(initial, str) and initial == "scenario":
        return check_initial(scenario_initial)
    return check_initial(initial)


#: Line styles of the estimators in the figures, in registration order; references are dotted.
ESTIMATOR_STYLES = ("-", "--", "-.")
STATE_LABELS = {"vx": "vx [m/s]", "vy": "vy [m/s]", "yaw_rate": "yaw rate [rad/s]"}


def plot_comparison(comparison: Comparison, directory) -> list:
    """``estimates.png`` (every estimate against the truth) and ``errors.png``."""
    from pathlib import Path

    plt = pyplot()
    directory = Path(directory)
    data = comparison.data
    stride = max(1, data.times.size // MAX_POINTS)
    t = data.times[::stride]
    compared = [(label, get(label.removesuffix(ESTIMATED_SUFFIX))) for label in comparison.estimates]
    model_based = [label for label, estimator in compared if estimator.role == "estimator"]
    styles = {label: ESTIMATOR_STYLES[index % len(ESTIMATOR_STYLES)] for index, label in enumerate(model_based)}
    settled_window = data.times >= data.t_from
    paths = []
    for kind in ("estimates", "errors"):
        figure, axes = plt.subplots(3, 1, figsize=(10.0, 8.0), sharex=True)
        for axis, state in zip(axes, ESTIMATE_FIELDS):
            truth = data.truth[state][::stride]
            if kind == "estimates":
                axis.plot(t, truth, color="k", lw=1.8, label="truth")
            drawn = [label for label, estimator in compared if state in estimator.estimates and (state != "yaw_rate" or estimator.role == "estimator")]
            for label in drawn:
                values = getattr(comparison.estimates[label], state)[::stride]
                axis.plot(t, values if kind == "estimates" else values - truth, ls=styles.get(label, ":"), lw=1.1, label=label)
            axis.set_ylabel(STATE_LABELS[state] if kind == "estimates" else f"error {STATE_LABELS[state]}")
            axis.grid(True, alpha=0.3)
            if kind == "errors":
                settled = np.abs(np.concatenate([getattr(comparison.estimates[label], state)[settled_window] - data.truth[state][settled_window] for label in model_based]))
                if settled.size and np.isfinite(settled).all() and settled.max() > 0:
                    axis.set_ylim(-1.2 * settled.max(), 1.2 * settled.max())
        axes[0].legend(loc="best", fontsize=8, ncol=3)
        axes[-1].set_xlabel("time [s]")
        title = "estimates against the truth" if kind == "estimates" else f"errors (axes scaled to the estimators at t >= {data.t_from:g} s)"
        figure.suptitle(f"{data.label}: {title}")
        figure.tight_layout()
        paths.append(save_figure(figure, directory / f"{kind}.png"))
    return paths
