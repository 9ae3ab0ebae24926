"""Error metrics of an estimate against the truth: RMSE, max error, convergence time."""

from __future__ import annotations

import numpy as np

from vestim.constants import SCORE_FROM
from vestim.layout import ESTIMATE_FIELDS, per_wheel

#: Error bands that define convergence, per state (m/s, m/s, rad/s).
CONVERGENCE_BAND = {"vx": 0.1, "vy": 0.05, "yaw_rate": 0.01}


def rmse(error: np.ndarray) -> float:
    """Root mean square of ``error`` (the samples to score, already selected)."""
    return float(np.sqrt(np.mean(error**2)))


def max_abs(error: np.ndarray) -> float:
    """Largest ``|error|``."""
    return float(np.max(np.abs(error)))


def convergence_time(t: np.ndarray, error: np.ndarray, band: float) -> float | None:
    """First time after which ``|error|`` stays within ``band`` to the end; None if never."""
    outside = np.flatnonzero(~(np.abs(error) <= band))
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == t.size - 1:
        return None
    return float(t[outside[-1] + 1])


def estimation_metrics(columns, t_from: float = SCORE_FROM) -> dict:
    """Metrics of ``vx_hat, vy_hat, yaw_rate_hat`` against ``vx, vy, yaw_rate``.

    Parameters
    ----------
    columns : mapping of column name to array
        Needs ``t`` and the truth and ``_hat`` columns.
    t_from : float
        RMSE and max error use the samples with ``t >= t_from`` [s].

    Returns
    -------
    dict
        ``{"t_from": .., "rmse": {...}, "max_abs_error": {...}, "convergence_time": {...}}``
        keyed by ``vx``, ``vy``, ``yaw_rate`` (SI units); a convergence time is None
        when the error never settles in its band (:data:`CONVERGENCE_BAND`).  With the
        friction used (``mu_hat_*``) and the road's (``mu_*``), also ``"friction"``: the RMSE and
        max error of the friction used over every wheel, and its last value per wheel.
    """
    t = np.asarray(columns["t"], dtype=float)
    window = t >= t_from
    if not np.any(window):
        raise ValueError(f"no samples at t >= {t_from} s")
    result = {"t_from": float(t_from), "rmse": {}, "max_abs_error": {}, "convergence_time": {}}
    for name in ESTIMATE_FIELDS:
        error = np.asarray(columns[f"{name}_hat"], dtype=float) - np.asarray(columns[name], dtype=float)
        result["rmse"][name] = rmse(error[window])
        result["max_abs_error"][name] = max_abs(error[window])
        result["convergence_time"][name] = convergence_time(t, error, CONVERGENCE_BAND[name])
    used, truth = per_wheel("mu_hat"), per_wheel("mu")
    if all(name in columns for name in used + truth):  # the friction used against the road's, every wheel
        error = np.concatenate([np.asarray(columns[hat], dtype=float)[window] - np.asarray(columns[name], dtype=float)[window] for hat, name in zip(used, truth)])
        result["friction"] = {"rmse": rmse(error), "max_abs_error": max_abs(error), "end": [float(np.asarray(columns[hat])[-1]) for hat in used]}
    return result
