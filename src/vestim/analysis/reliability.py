"""`vestim reliability`: every estimator through sensor faults and edge-of-envelope driving.

Two kinds of case, each run with ESP-like sensor noise (:func:`vestim.simulation.sensors.esp`) and the
estimators (SMO, EKF, UKF) at 1 kHz on the same sensor rows, each started from the first
sample (as `vestim estimate` starts on a log):

- **sensor faults** on the ``paper`` scenario: one fault kind at a time, active in
  :data:`FAULT_WINDOW` (during the second lane change, braking on the mu-split), clean
  before and after;
- **edge scenarios** (the scenarios with a ``condition``: standstill, reverse, a locked
  wheel, wheel spin, large steering at low speed), the condition's window from the scenario.

For each case and estimator: RMSE of vx and vy during the window and after it, the largest
error during it, and the **recovery time**: from the window's end until both errors stay
within :data:`RECOVERY_BAND` to the end of the run (0 if they never leave it; None if they
are outside at the end).  Also whether every output is finite and how many samples the
estimator's guard flagged (:mod:`vestim.estimators.guard`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vestim.estimators.friction import ESTIMATED_SUFFIX, FRICTION_ESTIMATE_MODE, adaptation_for
from vestim.checks import first_unknown
from vestim.constants import COARSE_STEP
from vestim.errors import InputError
from vestim.estimators import estimators
from vestim.metrics import rmse
from vestim.physics.params import Vehicle, default_vehicle
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import ESP_NOISE, SensorModel

#: Band of the recovery time [m/s], on vx and vy.
RECOVERY_BAND = 0.5
#: Longest acceptable recovery [s] (the issue's acceptance for the edge scenarios).
RECOVERY_LIMIT = 2.0
#: Window of the sensor faults on `paper` [s].
FAULT_WINDOW = (7.0, 9.0)
#: Plant step of the study [s] (the sensors are sampled at 1 kHz).
STUDY_STEP = COARSE_STEP
#: Seed of the sensor noise.
STUDY_SEED = 1
#: Columns of reliability.csv, in order.
TABLE_COLUMNS = (
    "case", "kind", "estimator", "friction", "window_start", "window_end",
    "rmse_vx_during", "rmse_vy_during", "max_error_during", "rmse_vx_after", "rmse_vy_after",
    "recovery_time", "finite", "flagged_samples",
)  # fmt: skip

#: Sensor faults on `paper`, each active in FAULT_WINDOW only: name -> (what, SensorModel fields).
FAULTS = {
    "noise": ("ESP-like noise only (the baseline of every case)", {}),
    "bias-ay": ("lateral acceleration bias +0.5 m/s^2", {"bias": {"ay": 0.5}}),
    "bias-yaw-rate": ("yaw rate bias +0.02 rad/s (1.1 deg/s)", {"bias": {"yaw_rate": 0.02}}),
    "quantization": (
        "coarse quantisation: ax, ay 0.05 m/s^2, yaw rate 0.005 rad/s, wheels 0.5 rad/s, steer 0.005 rad",
        {"quantization": {"ax": 0.05, "ay": 0.05, "yaw_rate": 0.005, "steer": 0.005, **{f"omega_{w}": 0.5 for w in ("fl", "fr", "rl", "rr")}}},
    ),
    "delay": ("every channel 50 ms late", {"delay": {channel: 0.05 for channel in ESP_NOISE}}),
    "dropout": ("every channel missing (NaN)", {"dropouts": ((FAULT_WINDOW[0], FAULT_WINDOW[1], None),)}),
    "stuck-wheel": ("rear-left wheel speed frozen", {"stuck": {"omega_rl": FAULT_WINDOW[0]}}),
    "dead-wheel": ("front-left wheel speed reads 0", {"dead": {"omega_fl": FAULT_WINDOW[0]}}),
}


@dataclass(frozen=True)
class Case:
    """One row group of the table: a scenario, its sensor model, the window to score."""

    name: str
    kind: str  # "fault" or "edge"
    description: str
    scenario: str
    sensors: SensorModel  # the fault (applied inside the window only) on top of ESP noise
    window: tuple[float, float]  # s


def cases(names=None) -> list[Case]:
    """Every case of the study (or those in ``names``): the faults, then the edge scenarios."""
    found = []
    for name, (description, fields) in FAULTS.items():
        noise = dict(ESP_NOISE)
        found.append(Case(name, "fault", description, "paper", SensorModel(noise=noise, seed=STUDY_SEED, name=name, **fields), FAULT_WINDOW))
    for scenario in SCENARIOS.values():
        if scenario.condition is not None:
            found.append(Case(scenario.name, "edge", scenario.summary, scenario.name, SensorModel(noise=dict(ESP_NOISE), seed=STUDY_SEED, name="esp"), scenario.condition))
    if names is not None:
        unknown = first_unknown(names, {case.name for case in found})
        if unknown is not None:
            raise InputError(f"unknown reliability case '{unknown}' (known: {', '.join(case.name for case in found)})")
        found = [case for case in found if case.name in names]
    return found


def _windowed_faults(case: Case, columns: dict) -> dict:
    """The sensor columns with ESP noise everywhere and the case's fault inside its window only."""
    noisy = SensorModel(noise=dict(ESP_NOISE), seed=STUDY_SEED, name="esp").apply(columns)
    if case.kind != "fault":
        return noisy
    faulty = case.sensors.apply(columns)
    t = columns["t"]
    inside = (t >= case.window[0]) & (t < case.window[1])
    return {name: np.where(inside, faulty[name], noisy[name]) if name in noisy and name != "t" else noisy[name] for name in noisy}


def recovery_time(t: np.ndarray, errors: list, end: float, band: float = RECOVERY_BAND) -> float | None:
    """Time from ``end`` until every error stays within ``band`` to the last sample; None if not by then."""
    after = t >= end
    outside = np.zeros(t.size, dtype=bool)
    for error in errors:
        outside |= ~(np.abs(error) <= band)
    late = np.flatnonzero(outside & after)
    if late.size == 0:
        return 0.0
    if late[-1] == t.size - 1:
        return None
    return float(t[late[-1] + 1] - end)


def _rmse(error: np.ndarray) -> float | None:
    return rmse(error) if error.size else None


def run_case(case: Case, vehicle: Vehicle | None = None, dt: float = STUDY_STEP, friction: str | None = None, adaptation=None) -> list[dict]:
    """The table rows of one case, one per registered estimator.

    ``friction`` (``known`` or ``estimate``; default the case's scenario's) says what the
    estimators do with the friction; ``adaptation`` the settings of ``estimate`` (default: the defaults).
    """
    vehicle = default_vehicle() if vehicle is None else vehicle
    scenario = SCENARIOS[case.scenario]
    columns = simulate(scenario, vehicle, dt=dt, observer=False)  # every estimator runs on the recorded sensors below
    truth_finite = all(np.isfinite(values).all() for name, values in columns.items() if not name.endswith("_hat"))
    rows = scenario_rows(_windowed_faults(case, columns), scenario.observer_friction, scenario.observer_told_friction)
    t = columns["t"]
    start, end = case.window
    during = (t >= start) & (t < end)
    after = t >= end
    table = []
    mode = scenario.friction if friction is None else friction
    settings = adaptation_for(mode, adaptation)
    for estimator in estimators("estimator"):
        if settings is not None and not estimator.adapts_friction:
            continue  # not an estimator of the friction: it has no row with it estimated
        result = estimator.run(scenario.observer_vehicle(vehicle), t, rows, estimator.pick_options(scenario.gains), None, settings)
        error_vx = result.vx - columns["vx"]
        error_vy = result.vy - columns["vy"]
        finite = bool(truth_finite and np.isfinite(result.vx).all() and np.isfinite(result.vy).all() and np.isfinite(result.yaw_rate).all())
        largest = np.maximum(np.abs(error_vx[during]), np.abs(error_vy[during]))
        table.append(
            {
                "case": case.name,
                "kind": case.kind,
                "estimator": estimator.name,
                "friction": mode,
                "window_start": start,
                "window_end": end,
                "rmse_vx_during": _rmse(error_vx[during]),
                "rmse_vy_during": _rmse(error_vy[during]),
                "max_error_during": float(largest.max()) if largest.size else None,
                "rmse_vx_after": _rmse(error_vx[after]),
                "rmse_vy_after": _rmse(error_vy[after]),
                "recovery_time": recovery_time(t, [error_vx, error_vy], end),
                "finite": finite,
                "flagged_samples": int(np.sum(np.asarray(result.status) != "ok")),
            }
        )
    return table


def run_study(names=None, vehicle: Vehicle | None = None, dt: float = STUDY_STEP, progress=None, friction: str | None = None, adaptation=None) -> list[dict]:
    """Every case's rows (see :data:`TABLE_COLUMNS`); ``progress(done, total)`` after each case; ``friction``, ``adaptation`` as :func:`run_case`."""
    selected = cases(names)
    rows = []
    for index, case in enumerate(selected):
        rows.extend(run_case(case, vehicle, dt, friction, adaptation))
        if progress is not None:
            progress(index + 1, len(selected))
    return rows


def to_markdown(rows: list[dict]) -> str:
    """The study as a markdown table (errors in m/s, times in s; recovery 'never' if not by the end)."""
    described = {case.name: case.description for case in cases()}
    lines = [
        "| case | window [s] | estimator | RMSE vx / vy during | max error during | RMSE vx / vy after | recovery [s] | finite | flagged |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def number(value):
        return "" if value is None else f"{value:.3f}"

    for row in rows:
        recovery = "never" if row["recovery_time"] is None else f"{row['recovery_time']:.2f}"
        lines.append(
            f"| `{row['case']}` ({row['kind']}) | {row['window_start']:g}-{row['window_end']:g} | {row['estimator']}{ESTIMATED_SUFFIX if row['friction'] == FRICTION_ESTIMATE_MODE else ''} "
            f"| {number(row['rmse_vx_during'])} / {number(row['rmse_vy_during'])} | {number(row['max_error_during'])} "
            f"| {number(row['rmse_vx_after'])} / {number(row['rmse_vy_after'])} | {recovery} | {'yes' if row['finite'] else 'NO'} "
            f"| {row['flagged_samples']} |"
        )
    lines.append("")
    lines.append("Cases:")
    lines.extend(f"- `{name}`: {described[name]}" for name in dict.fromkeys(row["case"] for row in rows))
    return "\n".join(lines) + "\n"


__all__ = ["FAULTS", "FAULT_WINDOW", "RECOVERY_BAND", "TABLE_COLUMNS", "Case", "cases", "recovery_time", "run_case", "run_study", "to_markdown"]
