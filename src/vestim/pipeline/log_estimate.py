"""Estimating the state of a recorded drive: a whole log through the observer.

Missing samples (NaN or empty cells) inside a log are not fatal: the observer holds the
last valid value of that signal (the first valid one before it appears) and the output
``status`` says which signals were held; it also says what the estimator's guard did
(``skipped``, ``reset``, ``clamped``, ``covariance-reset``: :mod:`vestim.estimators.guard`).  A log is refused only when more than
``max_missing`` of its samples (default 20%) lack a measurement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from vestim.errors import InputError
from vestim.estimators.base import (
    E_VX,
    E_VY,
    E_YAW_RATE,
    ESTIMATE_SIZE,
    M_AX,
    M_AY,
    M_MU,
    M_OMEGA,
    M_STEER,
    M_YAW_RATE,
    MEASUREMENT_SIZE,
    EstimateResult,
    check_initial,
    initial_from_measurement,
)
from vestim.estimators.guard import status_labels
from vestim.estimators.smo import _smo_batch, gains_array
from vestim.io.logs import MAX_MISSING, Log, check_consistency
from vestim.physics.model import WHEELS, kernel_parameters
from vestim.physics.params import DEFAULT_GAINS, ObserverGains, Vehicle

#: Samples per chunk of a long log: the measurement rows of one chunk are built at a time.
CHUNK_SAMPLES = 65536
#: Measurement row columns filled from each log signal.
_SIGNAL_COLUMNS = {
    "ax": M_AX, "ay": M_AY, "yaw_rate": M_YAW_RATE, "steer": M_STEER,
    **{f"omega_{w}": M_OMEGA + i for i, w in enumerate(WHEELS)},
    **{f"mu_{w}": M_MU + i for i, w in enumerate(WHEELS)},
}  # fmt: skip


def _held(values: np.ndarray) -> np.ndarray:  # also used by vestim.analysis.compare
    """Forward-fill NaNs with the last valid value; leading NaNs take the first valid value."""
    valid = np.isfinite(values)
    index = np.where(valid, np.arange(values.size), 0)
    np.maximum.accumulate(index, out=index)
    filled = values[index]
    first = np.flatnonzero(valid)[0]
    filled[:first] = values[first]
    return filled


def held_signals(log: Log, vehicle: Vehicle, max_missing: float = MAX_MISSING):
    """The log's measurement signals with missing samples held, and the status of each sample.

    Returns
    -------
    signals : dict
        Signal name -> float64 array without NaN (a column of the log itself where nothing
        was missing, a filled copy otherwise); friction columns absent from the log are
        left out (the vehicle's nominal friction is used).
    status : pandas.Categorical[n]
        ``"ok"`` or ``"held:<signals>"`` for samples where a signal was missing.
    """
    count = len(log)
    signals = {}
    missing = {}
    for signal in _SIGNAL_COLUMNS:
        if signal not in log.columns:
            if signal.startswith("mu_"):
                continue
            raise InputError(f"{log.source}: missing column '{signal}'")
        values = log.columns[signal]
        absent = ~np.isfinite(values)
        if absent.all():
            raise InputError(f"{log.source}: column '{signal}' has no valid sample")
        if absent.any():
            missing[signal] = absent
            values = _held(values)
        signals[signal] = values
    codes = np.zeros(count, dtype=np.int32)
    labels = {"ok": 0}
    if missing:
        any_missing = np.zeros(count, dtype=bool)
        for absent in missing.values():
            any_missing |= absent
        fraction = float(any_missing.mean())
        if fraction > max_missing:
            raise InputError(
                f"{log.source}: {100 * fraction:.1f}% of the samples miss a measurement "
                f"(limit {100 * max_missing:g}%; most in '{max(missing, key=lambda s: missing[s].sum())}')"
            )
        for row in np.flatnonzero(any_missing):
            label = "held:" + "+".join(signal for signal, absent in missing.items() if absent[row])
            codes[row] = labels.setdefault(label, len(labels))
    status = pd.Categorical.from_codes(codes, categories=list(labels))
    return signals, status


def combined_status(held, guarded):
    """Per-sample status from the held signals (``held:...``) and the estimator's guard, joined by ``+``."""
    if not np.any(np.asarray(guarded) != "ok"):
        return held
    if not np.any(np.asarray(held) != "ok"):
        return guarded
    labels = [
        h if g == "ok" else g if h == "ok" else f"{h}+{g}" for h, g in zip(np.asarray(held, dtype=object), np.asarray(guarded, dtype=object))
    ]
    return pd.Categorical(labels)


def measurement_rows(signals: dict, vehicle: Vehicle, start: int, stop: int, out: np.ndarray | None = None) -> np.ndarray:
    """Rows ``start:stop`` of the observer's measurement matrix from :func:`held_signals`."""
    rows = np.empty((stop - start, MEASUREMENT_SIZE)) if out is None else out[: stop - start]
    for signal, column in _SIGNAL_COLUMNS.items():
        rows[:, column] = signals[signal][start:stop] if signal in signals else vehicle.nominal_mu
    return rows


def measurements_from_log(log: Log, vehicle: Vehicle, max_missing: float = MAX_MISSING):
    """The whole measurement matrix (n, MEASUREMENT_SIZE) and the status of each sample."""
    signals, status = held_signals(log, vehicle, max_missing)
    return measurement_rows(signals, vehicle, 0, len(log)), status


@dataclass(frozen=True)
class LogEstimate:
    """The estimate of a log, and its errors against the log's reference if it has one."""

    result: EstimateResult
    metrics: dict | None  # RMSE and max abs error of vx, vy, beta against the reference

    def to_pandas(self):
        return self.result.to_pandas()


def reference_metrics(log: Log, result: EstimateResult) -> dict | None:
    """RMSE and max abs error of the estimate against the log's reference vx, vy (and sideslip)."""
    if not log.has_reference:
        return None
    metrics = {"samples": len(log), "rmse": {}, "max_abs_error": {}}
    reference = {name: log.columns[name] for name in ("vx", "vy") if name in log.columns}
    estimates = {"vx": result.vx, "vy": result.vy}
    if "vx" in reference and "vy" in reference:
        reference["beta"] = np.arctan2(reference["vy"], reference["vx"])
        estimates["beta"] = result.sideslip
    for name, truth in reference.items():
        error = estimates[name] - truth
        valid = np.isfinite(error)
        metrics["rmse"][name] = float(np.sqrt(np.mean(error[valid] ** 2))) if valid.any() else None
        metrics["max_abs_error"][name] = float(np.max(np.abs(error[valid]))) if valid.any() else None
    return metrics


def estimate(
    log: Log,
    vehicle: Vehicle,
    gains: ObserverGains | None = None,
    initial=None,
    max_missing: float = MAX_MISSING,
    observer: str = "smo",
) -> LogEstimate:
    """Run the sliding mode observer over a whole recorded drive.

    Parameters
    ----------
    log : Log or pandas.DataFrame
        From :func:`vestim.io.logs.read_log`, or a DataFrame in vestim's schema.
    vehicle : Vehicle
    gains : ObserverGains, optional
        Default :data:`vestim.physics.params.DEFAULT_GAINS`.
    initial : (vx, vy, yaw_rate), optional
        Default from the log: vx from the mean wheel speed, vy = 0, r measured.
    max_missing : float
        Largest fraction of samples allowed to miss a measurement (held, flagged).
    observer : {"smo", "ekf", "ukf"}
        The estimator (the Kalman filters with their default tuning).

    Returns
    -------
    LogEstimate
        ``.result`` (an :class:`~vestim.estimators.base.EstimateResult` with ``status``) and
        ``.metrics`` against the reference, if the log has one.
    """
    if not isinstance(log, Log):
        log = Log.from_pandas(log)
    if not 0.0 <= max_missing <= 1.0:
        raise InputError(f"max_missing must be a fraction in [0, 1], got {max_missing!r}")
    from vestim.estimators import ESTIMATORS

    if observer not in ESTIMATORS:
        raise InputError(f"unknown observer '{observer}' (known: {', '.join(ESTIMATORS)})")
    check_consistency(log, vehicle)
    signals, status = held_signals(log, vehicle, max_missing)
    if observer != "smo":
        filtered = ESTIMATORS[observer](vehicle, log.columns["t"], measurement_rows(signals, vehicle, 0, len(log)), initial=initial)
        result = EstimateResult(
            estimator=observer, t=filtered.t, vx=filtered.vx, vy=filtered.vy, yaw_rate=filtered.yaw_rate,
            status=combined_status(status, filtered.status),
        )  # fmt: skip
        return LogEstimate(result=result, metrics=reference_metrics(log, result))
    times = np.ascontiguousarray(log.columns["t"], dtype=float)
    first = measurement_rows(signals, vehicle, 0, 1)[0]
    state = initial_from_measurement(first, vehicle.wheel_radius) if initial is None else check_initial(initial)
    params = kernel_parameters(vehicle)
    gains_flat = gains_array(DEFAULT_GAINS if gains is None else gains)
    out = np.empty((times.size, ESTIMATE_SIZE))
    flags = np.zeros(times.size, dtype=np.uint8)
    buffer = np.empty((min(CHUNK_SAMPLES, times.size), MEASUREMENT_SIZE))
    for start in range(0, times.size, CHUNK_SAMPLES):  # bounded memory for logs of any length
        stop = min(start + CHUNK_SAMPLES, times.size)
        rows = measurement_rows(signals, vehicle, start, stop, buffer)
        next_time = times[stop] if stop < times.size else np.nan
        _smo_batch(params.vehicle, params.tyre, gains_flat, times[start:stop], rows, state, out[start:stop], flags[start:stop], next_time)
    result = EstimateResult(
        estimator="smo", t=times, vx=out[:, E_VX], vy=out[:, E_VY], yaw_rate=out[:, E_YAW_RATE],
        status=combined_status(status, status_labels(flags)),
    )  # fmt: skip
    return LogEstimate(result=result, metrics=reference_metrics(log, result))
