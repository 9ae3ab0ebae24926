"""An honest real-data protocol: fit on the first part of a drive, evaluate on the rest.

`vestim validate LOG --vehicle BASE --split T`: the lateral tyre curves (and the yaw inertia
and CG position where the data determine them) are fitted on ``t < T`` only
(:mod:`vestim.analysis.identify`); every estimator then runs over the whole log with the fitted
vehicle and is scored on ``t >= T`` against the log's reference: sideslip (beta) RMSE and
max error, vy RMSE.  The peer baseline, a linear single-track Kalman filter, gets the same
fitted vehicle (its linear cornering stiffnesses fitted on the same samples) and its noise
settings tuned on ``t < T`` by a grid; vestim's estimators run with their defaults.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from vestim.errors import InputError

#: Grid of the linear KF's noise settings tried on the fit part: process (vy, r), ay noise.
LINEAR_GRID = {"process_vy": (0.1, 0.5, 2.0), "process_r": (0.05, 0.2, 1.0), "measurement_ay": (0.3, 1.0, 3.0)}
#: Columns of the validation table.
TABLE = ("estimator", "rmse_beta_deg", "max_abs_beta_deg", "rmse_vy", "rmse_vx")


@dataclass(frozen=True)
class Validation:
    fit: object  # TyreFit
    rows: list  # dicts keyed by TABLE, scored on t >= split
    estimates: dict  # name -> EstimateResult
    split: float
    reference: dict  # "t", "vx", "vy", "beta"
    linear_tuning: object  # the LinearTuning chosen on the fit part

    def to_markdown(self) -> str:
        lines = ["| " + " | ".join(TABLE) + " |", "|" + "---|" * len(TABLE)]
        for row in self.rows:
            cells = [f"`{row['estimator']}`"] + [("" if not np.isfinite(row[c]) else f"{row[c]:.3f}") for c in TABLE[1:]]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


def _beta_rmse(result, reference, window):
    return float(np.degrees(np.sqrt(np.mean((np.arctan2(result.vy, result.vx) - reference["beta"])[window] ** 2))))


def validate(log, base_vehicle, gains, split: float) -> Validation:
    """Fit on ``t < split``, score every estimator on ``t >= split``."""
    from vestim.pipeline.log_estimate import measurements_from_log
    from vestim.estimators import ESTIMATORS
    from vestim.estimators.linear_kf import LinearTuning, run_linear_kf
    from vestim.analysis.identify import fit_tyres
    from vestim.io.logs import check_consistency

    t = log.columns["t"]
    if not (t[0] < split < t[-1]):
        raise InputError(f"{log.source}: --split {split:g} s must lie inside the log ({t[0]:g} .. {t[-1]:g} s)")
    fit = fit_tyres(log, base_vehicle, until=split)
    vehicle = fit.vehicle
    check_consistency(log, vehicle)
    rows_measured, _ = measurements_from_log(log, vehicle)
    reference = {"t": t, "vx": log.columns["vx"], "vy": log.columns["vy"]}
    reference["beta"] = np.arctan2(reference["vy"], reference["vx"])
    fit_part, evaluation = t < split, t >= split
    estimates = {}
    for name, run in ESTIMATORS.items():
        extra = {"gains": gains} if name == "smo" else {}
        estimates[name] = run(vehicle, t, rows_measured, **extra)
    best = None
    for qv, qr, ra in itertools.product(*LINEAR_GRID.values()):
        tuning = LinearTuning(process=(qv, qr), measurement=(0.01, ra))
        candidate = run_linear_kf(vehicle, t, rows_measured, tuning, stiffness=fit.cornering_stiffness)
        score = _beta_rmse(candidate, reference, fit_part)  # chosen on the fit part only
        if best is None or score < best[0]:
            best = (score, tuning, candidate)
    estimates["linear_kf"] = best[2]
    from vestim.estimators.references import zero_vy_reference

    estimates["zero_vy"] = zero_vy_reference(vehicle, t, rows_measured)
    rows = []
    for name, result in estimates.items():
        beta_error = np.degrees(np.arctan2(result.vy, result.vx) - reference["beta"])[evaluation]
        rows.append({
            "estimator": name,
            "rmse_beta_deg": float(np.sqrt(np.mean(beta_error**2))),
            "max_abs_beta_deg": float(np.max(np.abs(beta_error))),
            "rmse_vy": float(np.sqrt(np.mean((result.vy - reference["vy"])[evaluation] ** 2))),
            "rmse_vx": float(np.sqrt(np.mean((result.vx - reference["vx"])[evaluation] ** 2))),
        })  # fmt: skip
    return Validation(fit=fit, rows=rows, estimates=estimates, split=split, reference=reference, linear_tuning=best[1])


def plot_validation(validation: Validation, path) -> None:
    """Sideslip estimates against the reference on the evaluation part."""
    from pathlib import Path

    from vestim.plots import _pyplot, _save

    plt = _pyplot()
    t = validation.reference["t"]
    window = t >= validation.split
    figure, axes = plt.subplots(2, 1, figsize=(11.0, 6.5), sharex=True)
    axes[0].plot(t[window], np.degrees(validation.reference["beta"][window]), color="k", lw=1.6, label="reference (INS)")
    for name, style in (("smo", "-"), ("ukf", "--"), ("linear_kf", ":")):
        beta = np.degrees(np.arctan2(validation.estimates[name].vy, validation.estimates[name].vx))
        axes[0].plot(t[window], beta[window], ls=style, lw=1.0, label=name)
        axes[1].plot(t[window], (beta - np.degrees(validation.reference["beta"]))[window], ls=style, lw=1.0, label=name)
    axes[0].set_ylabel("sideslip [deg]")
    axes[1].set_ylabel("error [deg]")
    axes[1].set_xlabel("time [s]")
    for axis in axes:
        axis.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    figure.suptitle(f"Evaluation part (t >= {validation.split:g} s), vehicle fitted on t < {validation.split:g} s")
    figure.tight_layout()
    _save(figure, Path(path))
