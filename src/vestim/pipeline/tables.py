"""Several estimators' estimates side by side in one table, with the truth and the inputs they saw.

The layout (``estimates.parquet`` of `vestim compare` and `validate`): ``t``; the truth or
reference ``vx``, ``vy``, ``yaw_rate``; the inputs by their signal names (``ax``, ``ay``,
``steer``, ``omega_*``, ``mu_*``); then per estimator ``<name>.<state>_hat`` for each state it
estimates and ``<name>.status``  (:func:`vestim.layout.estimate_column`), and for an estimator that
uses the friction ``<name>.mu_hat_fl`` .. ``<name>.mu_hat_rr`` and ``<name>.friction_status``.
"""

from __future__ import annotations

import numpy as np

from vestim.layout import FRICTION_COLUMNS, MEASUREMENT_FIELDS, STD_COLUMNS, WHEEL_COUNT, estimate_column


def side_by_side(t: np.ndarray, truth: dict, inputs: dict, results: dict):
    """The table as a DataFrame.

    Parameters
    ----------
    t : array, s
    truth : dict
        ``"vx"``, ``"vy"``, ``"yaw_rate"`` (any subset) -> arrays.
    inputs : dict
        signal name -> array (see :func:`measurement_inputs`).
    results : dict
        estimator name -> (:class:`~vestim.estimators.base.EstimateResult`, the states it estimates).
    """
    import pandas as pd

    columns = {"t": np.asarray(t, dtype=float)}
    columns.update({name: np.asarray(values, dtype=float) for name, values in truth.items()})
    columns.update({name: np.asarray(values, dtype=float) for name, values in inputs.items() if name not in columns})
    for name, (result, states) in results.items():
        for state in states:
            columns[estimate_column(name, f"{state}_hat")] = np.asarray(getattr(result, state), dtype=float)
        std = getattr(result, "std", None)
        if std is not None and np.isfinite(std).any():  # its standard deviations (vestim.estimators.uncertainty)
            for index, column in enumerate(STD_COLUMNS):
                columns[estimate_column(name, column)] = np.asarray(std[:, index], dtype=float)
        if result.status is not None:
            columns[estimate_column(name, "status")] = pd.Categorical(np.asarray(result.status, dtype=object).astype(str))
        if result.mu is not None:  # the friction it used
            for wheel, column in enumerate(FRICTION_COLUMNS[:WHEEL_COUNT]):
                columns[estimate_column(name, column)] = np.asarray(result.mu[:, wheel], dtype=float)
            columns[estimate_column(name, FRICTION_COLUMNS[-1])] = pd.Categorical(np.asarray(result.friction, dtype=object).astype(str))
    return pd.DataFrame(columns)


def measurement_inputs(measurements: np.ndarray) -> dict:
    """The inputs of measurement rows (n, MEASUREMENT_SIZE) by signal name; the yaw rate as ``yaw_rate_measured`` (``yaw_rate`` is the truth's)."""
    return {("yaw_rate_measured" if name == "yaw_rate" else name): measurements[:, index] for index, name in enumerate(MEASUREMENT_FIELDS)}


__all__ = ["measurement_inputs", "side_by_side"]
