"""Calibrate the ``*_std`` columns on a drive with a reference: ``vestim calibrate-uncertainty``.

Split conformal prediction on a drive: the estimator runs as ``vestim estimate`` runs it (its
defaults, the safety net after it) on the part with a reference (``t < until``); each sample's
score is ``|error| / std``; the new scale of a state is its old scale times the conformal
quantile of the scores, ``ceil((n + 1) COVERAGE) / n`` of the ``n`` scores, over :data:`Z_95`,
so that on that part the 95% interval ``+-1.96 std`` covers 95% of the errors.  A drive's
errors are correlated over seconds, so the samples are not exchangeable and the finite-sample
guarantee is nominal: what counts is the coverage on a part not calibrated on
(docs/uncertainty.md measures it).  The calibration needs :data:`MIN_BLOCKS` blocks of
:data:`BLOCK_TIME` with a reference, so that a few seconds of a drive are not trusted as a
whole one.  (Taking each block's quantile and the conformal quantile over the blocks instead is
the worst block's below 39 blocks: it covered 96.5-99.3% on the Stanford drive's held-out part
against the 95% asked.)  The yaw rate has no reference in a log: its scale is kept.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from vestim.errors import InputError, shown
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.io.logs import Log
from vestim.layout import STD_VX, STD_VY
from vestim.physics.params import VehicleFile
from vestim.physics.uncertainty import DEFAULT_UNCERTAINTY, UncertaintyModel

#: The coverage the intervals are calibrated to [-]: the 95% interval.
COVERAGE = 0.95
#: The standard normal's two-sided 95% point: ``+-Z_95 std`` is the 95% interval.
Z_95 = 1.959963984540054
#: Length [s] of the blocks of time the scores are taken in.
BLOCK_TIME = 10.0
#: Fewest blocks with a reference a calibration needs.
MIN_BLOCKS = 5


def conformal_scale(times: np.ndarray, errors: np.ndarray, std: np.ndarray, block_time: float = BLOCK_TIME) -> tuple[float, int]:
    """The factor on ``std`` that makes ``+-Z_95 std`` cover :data:`COVERAGE` of ``errors`` (module docstring), and the number of blocks with a reference.

    Samples with a non-finite error or std are left out; an :class:`InputError` with fewer than :data:`MIN_BLOCKS` blocks.
    """
    usable = np.isfinite(errors) & np.isfinite(std) & (std > 0.0)
    scores, times = np.abs(errors[usable]) / std[usable], times[usable]
    if scores.size == 0:
        raise InputError("no sample with a reference and a finite interval to calibrate on")
    blocks = np.unique(np.floor((times - times[0]) / block_time)).size
    if blocks < MIN_BLOCKS:
        raise InputError(f"{blocks} block(s) of {block_time:g} s with a reference: a calibration needs at least {MIN_BLOCKS}")
    level = min(1.0, math.ceil((scores.size + 1) * COVERAGE) / scores.size)
    return float(np.quantile(scores, level, method="higher")) / Z_95, blocks


@dataclass(frozen=True)
class Calibration:
    """What calibrating the intervals on a drive gave."""

    estimator: str
    until: float | None  # s: calibrated on t < until (None: on the whole drive)
    blocks: int
    before: UncertaintyModel
    after: UncertaintyModel
    coverage_before: tuple[float, float]  # -, of the 95% interval of vx, vy on the calibration part, before
    coverage_after: tuple[float, float]  # -, the same after

    def vehicle_file(self, base: VehicleFile) -> VehicleFile:
        """``base`` with the calibrated ``[uncertainty]``."""
        return dataclasses.replace(base, uncertainty=self.after)

    def summary(self) -> str:
        return (
            f"{self.estimator}: calibrated on {'the whole drive' if self.until is None else f't < {self.until:g} s'} ({self.blocks} blocks of {BLOCK_TIME:g} s); "
            f"scale_vx {self.before.scale_vx:.3g} -> {self.after.scale_vx:.3g}, scale_vy {self.before.scale_vy:.3g} -> {self.after.scale_vy:.3g}; "
            f"95% interval covers vx {100 * self.coverage_before[0]:.1f}% -> {100 * self.coverage_after[0]:.1f}%, "
            f"vy {100 * self.coverage_before[1]:.1f}% -> {100 * self.coverage_after[1]:.1f}% of that part"
        )


def interval_coverage(errors: np.ndarray, std: np.ndarray) -> float:
    """The share [-] of ``errors`` inside their 95% intervals ``+-Z_95 std``, over the samples where both are finite (NaN: none)."""
    usable = np.isfinite(errors) & np.isfinite(std)
    return float(np.mean(np.abs(errors[usable]) <= Z_95 * std[usable])) if usable.any() else math.nan


def interval_width(std: np.ndarray) -> float:
    """The mean width ``2 Z_95 std`` of the 95% intervals, in ``std``'s unit (NaN: no finite std)."""
    return float(2.0 * Z_95 * np.nanmean(std)) if np.isfinite(std).any() else math.nan


def calibrate_uncertainty(log: Log, vehicle_file: VehicleFile, observer: str = SMO_NAME, until: float | None = None) -> Calibration:
    """Calibrate the scales of the file's ``[uncertainty]`` on ``log`` (its reference vx, vy, on ``t < until``; module docstring)."""
    from vestim.pipeline.log_estimate import estimate

    columns = log.columns
    if "vx" not in columns or "vy" not in columns or not (np.isfinite(columns["vx"]).any() and np.isfinite(columns["vy"]).any()):
        raise InputError(f"{shown(log.source)}: no reference vx, vy to calibrate the intervals on (a log with columns vx, vy)")
    times = columns["t"]
    part = np.ones(times.size, dtype=bool) if until is None else times < float(until)
    if not part.any():
        raise InputError(f"{shown(log.source)}: no sample before --until {until:g} s")
    before = DEFAULT_UNCERTAINTY if vehicle_file.uncertainty is None else vehicle_file.uncertainty
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checks warn through `vestim estimate`; here they would repeat
        result = estimate(log, vehicle_file.vehicle, vehicle_file.observer_gains, observer=observer, options=vehicle_file.filter_tuning, uncertainty=before).result
    errors = {"vx": (result.vx - columns["vx"])[part], "vy": (result.vy - columns["vy"])[part]}
    std = {"vx": result.std[part, STD_VX], "vy": result.std[part, STD_VY]}
    try:
        factor_vx, blocks = conformal_scale(times[part], errors["vx"], std["vx"])
        factor_vy, _ = conformal_scale(times[part], errors["vy"], std["vy"])
    except InputError as error:  # too little of the drive: say which
        raise InputError(f"{shown(log.source)}: {error}") from None
    after = before.replace(scale_vx=before.scale_vx * factor_vx, scale_vy=before.scale_vy * factor_vy)
    return Calibration(
        estimator=observer, until=None if until is None else float(until), blocks=blocks, before=before, after=after,
        coverage_before=(interval_coverage(errors["vx"], std["vx"]), interval_coverage(errors["vy"], std["vy"])),
        coverage_after=(interval_coverage(errors["vx"], factor_vx * std["vx"]), interval_coverage(errors["vy"], factor_vy * std["vy"])),
    )  # fmt: skip


__all__ = ["BLOCK_TIME", "COVERAGE", "Calibration", "Z_95", "calibrate_uncertainty", "conformal_scale", "interval_coverage", "interval_width"]
