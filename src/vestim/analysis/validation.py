"""An honest real-data protocol: fit on the first part of a drive, evaluate on the rest.

`vestim validate LOG --vehicle BASE --split T`: the lateral tyre curves (and the yaw inertia
and CG position where the data determine them) are fitted on ``t < T`` only
(:mod:`vestim.analysis.identify`); every registered estimator then runs over the whole log
with the fitted vehicle and is scored on ``t >= T`` against the log's reference: sideslip
(beta) RMSE and max error, vy and vx RMSE.  The baselines (the linear single-track Kalman
filter) get the same fitted vehicle and have their settings chosen on ``t < T``
(:attr:`vestim.estimators.registry.Estimator.tune`, with the cornering stiffnesses fitted on
the same samples as a hint); vestim's estimators run twice: with the fitted file's settings
(the noise-aware defaults, from the sensor noise measured on the fit part) and with the
settings `vestim tune` chose on ``t < T`` (:mod:`vestim.analysis.tune`); the references
that estimate vy (vy = 0, open-loop integration) for scale.
"""

from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np

from vestim.analysis.identify import fit_tyres
from vestim.analysis.tune import DEFAULT_TRIALS, tune
from vestim.estimators.offsets import remove_offsets
from vestim.errors import InputError, shown
from vestim.estimators import estimators
from vestim.estimators.friction import FRICTION_KNOWN_MODE, LOG_FRICTION_DEFAULT, adaptation_for
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.io.logs import check_consistency
from vestim.analysis.calibration import interval_coverage, interval_width
from vestim.layout import STD_BETA
from vestim.metrics import max_abs, rmse
from vestim.physics.params import VehicleFile
from vestim.pipeline.log_estimate import measurements_from_log
from vestim.pipeline.sources import prefiltered_log
from vestim.plots import pyplot, save_figure

#: Appended to an estimator's name for its estimate with the tuned settings (``smo+tuned``) in the estimates and figures.
TUNED_SUFFIX = "+tuned"
#: Columns of the validation table.
TABLE = ("estimator", "settings", "friction", "rmse_beta_deg", "max_abs_beta_deg", "rmse_vy", "rmse_vx", "coverage_beta", "width_beta_deg")


@dataclass(frozen=True)
class Validation:
    fit: object  # TyreFit
    rows: list  # dicts keyed by TABLE, scored on t >= split
    estimates: dict  # name -> EstimateResult (name + TUNED_SUFFIX: with the tuned settings)
    split: float
    reference: dict  # "t", "vx", "vy", "beta"
    tuned: dict  # name -> the options a baseline chose on the fit part
    vehicle_file: VehicleFile  # the fitted (and tuned) vehicle file the estimators ran with
    tuning: object = None  # the TuneResult (None: not tuned)
    offsets: np.ndarray | None = None  # (n, 4) the sensor offsets removed before every estimator (None: not estimated)

    def to_markdown(self) -> str:
        lines = ["| " + " | ".join(TABLE) + " |", "|" + "---|" * len(TABLE)]
        for row in self.rows:
            cells = [f"`{row['estimator']}`", row["settings"], row["friction"] or ""] + [("" if not np.isfinite(row[c]) else f"{row[c]:.3f}") for c in TABLE[3:]]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


def _beta_error_deg(result, reference) -> np.ndarray:
    """Sideslip error [deg] of an estimate against the reference, every sample."""
    return np.degrees(np.arctan2(result.vy, result.vx) - reference["beta"])


def _scored(vehicle_file: VehicleFile, fit, t, rows, reference, fit_part, adaptation=None, tuned_only=False) -> dict:
    """Every estimator, baseline and vy reference run over the whole log (``tuned_only``: the estimators `vestim tune` tunes): name -> (estimator, result, tuned options).

    The estimators take the options of ``vehicle_file``; with ``adaptation`` (a
    FrictionAdaptation) the estimators that can estimate the friction do.
    """
    vehicle, runs = vehicle_file.vehicle, {}
    for estimator in estimators("estimator") if tuned_only else estimators("estimator", "baseline", "reference"):
        if tuned_only and not estimator.tunable:
            continue
        if "vy" not in estimator.estimates:
            continue  # scored by sideslip: a vx-only reference says nothing
        options = estimator.pick_options(*vehicle_file.options())
        if estimator.tune is not None:  # chosen on the fit part only
            options = estimator.tune(vehicle, t, rows, lambda result: rmse(_beta_error_deg(result, reference)[fit_part]), {"cornering_stiffness": fit.cornering_stiffness})
        settings = adaptation if estimator.adapts_friction else None
        runs[estimator.name] = (estimator, estimator.run(vehicle, t, rows, options, None, settings, vehicle_file.uncertainty), options)
    return runs


def interval_scores(result, beta_error: np.ndarray, part) -> dict:
    """``coverage_beta`` (the share [-] of ``beta_error`` [rad], on ``part``, inside the 95% interval ``+-Z_95 beta_std``) and ``width_beta_deg`` (its mean width); NaN without a ``std``."""
    if result.std is None:
        return {"coverage_beta": math.nan, "width_beta_deg": math.nan}
    std = result.std[part, STD_BETA]
    return {"coverage_beta": interval_coverage(beta_error, std), "width_beta_deg": math.degrees(interval_width(std))}


def _rows(runs: dict, label: str, mode: str, reference, evaluation) -> list:
    rows = []
    for name, (estimator, result, _) in runs.items():
        beta_error = _beta_error_deg(result, reference)[evaluation]
        rows.append({
            "estimator": name,
            "settings": label if estimator.role == "estimator" else ("fit part" if estimator.tune is not None else ""),
            "friction": (mode if estimator.adapts_friction else FRICTION_KNOWN_MODE) if estimator.uses_friction else None,
            "rmse_beta_deg": rmse(beta_error),
            "max_abs_beta_deg": max_abs(beta_error),
            "rmse_vy": rmse((result.vy - reference["vy"])[evaluation]),
            "rmse_vx": rmse((result.vx - reference["vx"])[evaluation]),
            **interval_scores(result, np.radians(beta_error), evaluation),
        })  # fmt: skip
    return rows


def validate(
    log, base: VehicleFile, split: float, checks: str = DEFAULT_CHECKS, friction: str | None = None, trials: int = DEFAULT_TRIALS, seed: int = 0, progress=None,
    offsets=None,
) -> Validation:  # fmt: skip
    """Fit on ``t < split``, tune on ``t < split``, score every estimator on ``t >= split``.

    ``base`` is the vehicle file the fit starts from (its tables are kept; a missing
    ``[sensors]`` is measured on the fit part, a missing ``[prefilter]`` chosen from that noise).
    ``log`` as read, not prefiltered: the estimators are tuned and scored behind the fitted file's prefilter.  ``trials`` per options type for
    :func:`vestim.analysis.tune.tune` (0: no tuning; the estimators are then scored with the
    fitted file's settings only).  ``checks``: :func:`vestim.io.log_checks.check_consistency`'s
    mode; ``friction``: ``known`` or ``estimate`` (default
    :data:`~vestim.estimators.friction.LOG_FRICTION_DEFAULT`, ``known``), with the file's ``[friction]`` settings; ``offsets`` (an
    OffsetTracking): every estimator, tuned and scored, on the signals less the sensor offsets
    learnt online (:mod:`vestim.estimators.offsets`).
    """
    t = log.columns["t"]
    if not (t[0] < split < t[-1]):
        raise InputError(f"{shown(log.source)}: the split time {split:g} s must lie inside the log ({t[0]:g} .. {t[-1]:g} s)")
    fit = fit_tyres(log, base.vehicle, until=split, prefilter=base.prefilter)
    fitted = fit.vehicle_file(base)
    log = prefiltered_log(log, fitted.prefilter)  # what the estimators see, tuned and scored
    check_consistency(log, fitted.vehicle, checks)
    tuning = None if trials == 0 else tune(log, fitted, until=split, trials=trials, seed=seed, friction=friction, progress=progress, checks=checks, offsets=offsets)
    rows_measured, _ = measurements_from_log(log, fitted.vehicle)
    removed = remove_offsets(fitted.vehicle, offsets, t, rows_measured)
    reference = {"t": t, "vx": log.columns["vx"], "vy": log.columns["vy"]}
    reference["beta"] = np.arctan2(reference["vy"], reference["vx"])
    finite = np.isfinite(reference["vx"]) & np.isfinite(reference["vy"])  # scored only where the reference is
    fit_part, evaluation = (t < split) & finite, (t >= split) & finite
    if not np.any(evaluation):
        raise InputError(f"{shown(log.source)}: no sample at t >= {split:g} s has a finite reference 'vx' and 'vy' to score the estimators on")
    mode = LOG_FRICTION_DEFAULT if friction is None else friction
    settings = adaptation_for(mode, base.friction)
    runs = _scored(fitted, fit, t, rows_measured, reference, fit_part, settings)
    rows = _rows(runs, "fitted file", mode, reference, evaluation)
    if tuning is not None:
        tuned_runs = _scored(tuning.vehicle_file, fit, t, rows_measured, reference, fit_part, settings, tuned_only=True)
        rows = [row for row in rows if row["settings"] == "fitted file"] + _rows(tuned_runs, "tuned", mode, reference, evaluation) + [
            row for row in rows if row["settings"] != "fitted file"
        ]  # fmt: skip
        runs = runs | {name + TUNED_SUFFIX: run for name, run in tuned_runs.items()}
    return Validation(
        fit=fit, rows=rows, estimates={name: run[1] for name, run in runs.items()}, split=split, reference=reference,
        tuned={name: run[2] for name, run in runs.items() if run[0].tune is not None}, vehicle_file=fitted if tuning is None else tuning.vehicle_file,
        tuning=tuning, offsets=removed,
    )  # fmt: skip


#: Line styles of the estimates in the sideslip figure, in registration order.
STYLES = ("-", "--", "-.", ":")


def plot_validation(validation: Validation, path) -> None:
    """Sideslip estimates of the estimators and baselines against the reference on the evaluation part."""
    from pathlib import Path

    plt = pyplot()
    t = validation.reference["t"]
    window = t >= validation.split
    figure, axes = plt.subplots(2, 1, figsize=(11.0, 6.5), sharex=True)
    axes[0].plot(t[window], np.degrees(validation.reference["beta"][window]), color="k", lw=1.6, label="reference (INS)")
    names = [estimator.name for estimator in estimators("estimator", "baseline")]
    drawn = [label for name in names for label in (name, name + TUNED_SUFFIX) if label in validation.estimates]
    for index, name in enumerate(drawn):
        beta = np.degrees(np.arctan2(validation.estimates[name].vy, validation.estimates[name].vx))
        style = STYLES[index % len(STYLES)]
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
    save_figure(figure, Path(path))
