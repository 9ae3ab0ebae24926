"""The steps every study chains: simulate, sense, measurement rows, estimate, score.

``vestim run`` (with another estimator or a sensor model), ``compare``, ``sweep``,
``reliability`` and ``bench`` all go through these functions::

    columns = simulate(scenario, vehicle, gains, dt)          # truth and ideal 1 kHz sensors
    sensed = sense(columns, sensors)                          # a sensor model's faults, if any
    rows = scenario_rows(sensed, scenario.observer_friction, scenario.observer_told_friction)  # what the estimators read
    result = estimator.run(observer_vehicle, columns["t"], rows, options, initial)
    metrics = estimation_metrics(with_estimates(columns, result))
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vestim.constants import COARSE_STEP
from vestim.estimators.friction import FRICTION_KNOWN, FRICTION_LABELS
from vestim.estimators.offsets import remove_offsets
from vestim.layout import FRICTION_COLUMNS, M_MU, OFFSET_COLUMNS, SENSOR_CHANNELS, WHEEL_COUNT, per_wheel
from vestim.pipeline.rows import measurement_rows
from vestim.simulation.loop import run_scenario


def simulate(scenario, vehicle=None, gains=None, dt: float = COARSE_STEP, observer: bool = True) -> dict:
    """The recorded columns of a run of ``scenario`` (:data:`vestim.layout.RECORD_COLUMNS`, 1 kHz rows).

    The in-loop observer's estimates are in the ``*_hat`` columns; ``gains`` are its gains
    (default: the scenario's).  ``observer=False``: the plant alone, ``*_hat`` left NaN, for
    a caller that estimates on the recorded sensors afterwards.
    """
    return dict(run_scenario(scenario, vehicle, gains, dt=dt, observer=observer).columns)


def sense(columns: dict, sensors=None) -> dict:
    """The columns as a sensor model (:mod:`vestim.simulation.sensors`) delivers them; ideal sensors if None."""
    return columns if sensors is None else sensors.apply(columns)


def scenario_rows(sensed: dict, friction_scale: float = 1.0, told: float | None = None) -> np.ndarray:
    """Measurement rows from (sensed) simulation columns, the friction the estimators are told scaled by ``friction_scale``.

    The friction told is the road's (the columns' ``mu_*``), or ``told`` on every wheel where
    given (a scenario whose observer is told nothing: :attr:`~vestim.simulation.scenarios.Scenario.observer_told_friction`).
    """
    rows, _ = measurement_rows(sensed, source="sensor columns", friction_scale=friction_scale)
    if told is not None:
        rows[:, M_MU : M_MU + WHEEL_COUNT] = friction_scale * told
    return rows


def with_estimates(columns: dict, result, sensed: dict | None = None) -> dict:
    """A copy of ``columns`` whose ``*_hat`` columns (the friction used too) are ``result``'s; with ``sensed``, the ``<channel>_measured`` columns too."""
    updated = dict(columns)
    if sensed is not None:
        updated.update({f"{channel}_measured": sensed[channel] for channel in SENSOR_CHANNELS})
    updated.update(vx_hat=result.vx, vy_hat=result.vy, yaw_rate_hat=result.yaw_rate)
    if result.mu is not None:
        updated.update(zip(FRICTION_COLUMNS, (*result.mu.T, np.asarray(result.friction))))
    if result.offsets is not None:
        updated.update(zip(OFFSET_COLUMNS, result.offsets.T))
    return updated


def with_told_friction(columns: dict, scenario) -> dict:
    """A copy of ``columns`` with the friction a scenario's observer is told (``mu_hat_*``, status ``known``): the in-loop observer's."""
    updated = dict(columns)
    count = np.asarray(columns["t"]).shape[0]
    for hat, road in zip(FRICTION_COLUMNS, per_wheel("mu")):
        told = columns[road] if scenario.observer_told_friction is None else np.full(count, scenario.observer_told_friction)
        updated[hat] = scenario.observer_friction * np.asarray(told)
    updated[FRICTION_COLUMNS[-1]] = np.full(count, FRICTION_LABELS[FRICTION_KNOWN], dtype=object)
    return updated


def estimate_scenario(
    estimator, scenario, vehicle, columns: dict, sensors=None, options=None, friction_scale=None, observer_vehicle=None, initial=None, friction=None,
    offsets=None,
):  # fmt: skip
    """Run ``estimator`` on a scenario run's sensors: the result and the sensed columns.

    The estimator gets the scenario's observer vehicle, friction factor and initial state,
    or ``observer_vehicle``, ``friction_scale`` and ``initial`` where given (a sweep run's draws);
    with ``friction`` (a FrictionAdaptation) it estimates the friction from the one it is told;
    with ``offsets`` (an OffsetTracking) the sensor offsets are estimated and removed first.
    """
    sensed = sense(columns, sensors)
    rows = scenario_rows(sensed, scenario.observer_friction if friction_scale is None else friction_scale, scenario.observer_told_friction)
    start = scenario.observer_initial if initial is None else initial
    vehicle = scenario.observer_vehicle(vehicle) if observer_vehicle is None else observer_vehicle
    removed = remove_offsets(vehicle, offsets, columns["t"], rows)
    result = estimator.run(vehicle, columns["t"], rows, options, start, friction)
    return (result if removed is None else dataclasses.replace(result, offsets=removed)), sensed


__all__ = ["estimate_scenario", "scenario_rows", "sense", "simulate", "with_estimates"]
