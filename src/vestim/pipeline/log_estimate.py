"""Estimating the state of a recorded drive: a whole log through the observer.

Missing samples (NaN or empty cells) inside a log are not fatal: the observer holds the
last valid value of that signal (the first valid one before it appears) and the output
``status`` says which signals were held; it also says what the estimator's guard did
(``skipped``, ``reset``, ``clamped``, ``covariance-reset``: :mod:`vestim.estimators.guard`).  A log is refused only when more than
``max_missing`` of its samples (default 20%) lack a measurement.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from vestim.estimators import get
from vestim.estimators.base import EstimateArrays, EstimateResult, check_times
from vestim.estimators.friction import FRICTION_KNOWN_MODE, LOG_FRICTION_DEFAULT, adaptation_for
from vestim.estimators.offsets import OFFSET_COUNT, remove_offsets
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.estimators.safety_net import SAFETY_NET_DEFAULT, SAFETY_NET_OFF, NetOutputs, SafetyNet, check_safety_net_mode
from vestim.estimators.uncertainty import check_max_beta_std, confidence_status
from vestim.layout import E_VX, E_VY
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.io.logs import MAX_MISSING, PART_SAMPLES, Log, check_consistency
from vestim.physics.adaptation import FrictionAdaptation
from vestim.physics.offsets import OffsetTracking
from vestim.physics.params import ObserverGains, Vehicle
from vestim.physics.uncertainty import UncertaintyModel
from vestim.pipeline.log_stream import ErrorSums, PartEstimator, finite_counts
from vestim.pipeline.rows import HeldSignals, check_max_missing, combined_status, held_signals, measurement_rows


def measurements_from_log(log: Log, vehicle: Vehicle, max_missing: float = MAX_MISSING):
    """The measurement matrix (n, MEASUREMENT_SIZE) of a log and the status of each sample (held signals)."""
    return measurement_rows(log.columns, log.source, nominal_mu=vehicle.nominal_mu, max_missing=max_missing)


@dataclass(frozen=True)
class LogEstimate:
    """The estimate of a log, and its errors against the log's reference if it has one."""

    result: EstimateResult
    metrics: dict | None  # RMSE and max abs error of vx, vy, beta against the reference
    friction: str = FRICTION_KNOWN_MODE  # "known" or "estimate": what the estimator did with the friction

    def to_pandas(self):
        return self.result.to_pandas()


def estimate_in_parts(
    estimator, vehicle: Vehicle, times, signals: HeldSignals, options=None, initial=None, part_samples: int = PART_SAMPLES, friction=None, offsets=None,
    safety_net: str = SAFETY_NET_OFF,
    uncertainty: UncertaintyModel | None = None,
) -> EstimateResult:
    """``estimator`` over a log a part of ``part_samples`` samples at a time (:attr:`~vestim.estimators.registry.Estimator.runner`).

    The same estimate as the whole log at once, without its whole measurement matrix: the
    memory is the log's columns and the estimate.  ``friction`` (a FrictionAdaptation) adapts the friction;
    ``offsets`` (an OffsetTracking) estimates the sensor offsets and removes them from each part first;
    ``safety_net`` ``on`` applies the safety net after the estimator (:mod:`vestim.estimators.safety_net`).
    """
    times = np.ascontiguousarray(times, dtype=float)
    check_times(times)
    stepper = PartEstimator(estimator, vehicle, estimator.defaults if options is None else options, initial, friction, offsets, safety_net, uncertainty)
    arrays = EstimateArrays.empty(times.size)
    removed = np.empty((times.size, OFFSET_COUNT)) if stepper.removes_offsets else None
    net = NetOutputs.empty(times.size) if stepper.has_safety_net else None
    for start in range(0, times.size, part_samples):
        stop = min(times.size, start + part_samples)
        next_time = times[stop] if stop < times.size else math.nan
        stepper.estimate_into(times[start:stop], signals.rows(start, stop), arrays.part(start, stop), None if removed is None else removed[start:stop], next_time,
                              None if net is None else net.part(start, stop))  # fmt: skip
    return stepper.result_of(arrays, times, removed, net)


def with_safety_net(vehicle: Vehicle, result: EstimateResult, rows: np.ndarray) -> EstimateResult:
    """``result`` (of a whole log, ``rows`` its measurement rows) through the safety net (:mod:`vestim.estimators.safety_net`)."""
    estimates = np.column_stack([result.vx, result.vy, result.yaw_rate])
    net, std = NetOutputs.empty(result.t.size), None if result.std is None else result.std.copy()
    SafetyNet(vehicle).apply(result.t, rows, estimates, net, std)
    return dataclasses.replace(result, vx=estimates[:, E_VX].copy(), vy=estimates[:, E_VY].copy(), std=std, **net.fields())


def reference_metrics(log: Log, result: EstimateResult) -> dict | None:
    """RMSE and max abs error of the estimate against the log's reference vx, vy (and sideslip) where it is finite.

    :class:`~vestim.pipeline.log_stream.ErrorSums` of the whole log.

    None without a reference, or with reference columns that have no finite value (one warning).
    """
    errors = ErrorSums.for_reference(log.source, finite_counts(log.columns))
    if errors is None:
        return None
    errors.add(log.columns, result)
    return errors.metrics(len(log))


def estimate(
    log: Log,
    vehicle: Vehicle,
    gains: ObserverGains | None = None,
    initial=None,
    max_missing: float = MAX_MISSING,
    observer: str = SMO_NAME,
    options=None,
    checks: str = DEFAULT_CHECKS,
    friction: str | None = None,
    adaptation: FrictionAdaptation | None = None,
    offsets: OffsetTracking | None = None,
    safety_net: str = SAFETY_NET_DEFAULT,
    uncertainty: UncertaintyModel | None = None,
    max_beta_std: float | None = None,
) -> LogEstimate:
    """Run an estimator over a whole recorded drive.

    Parameters
    ----------
    log : Log or pandas.DataFrame
        From :func:`vestim.io.logs.read_log`, or a DataFrame in vestim's schema.
    vehicle : Vehicle
    gains : ObserverGains, optional
        Observer gains (a vehicle file's ``[observer]`` table), for the estimators that take them.
    initial : (vx, vy, yaw_rate), optional
        Default from the log: vx from the mean wheel speed, vy = 0, r measured.
    max_missing : float
        Largest fraction of samples allowed to miss a measurement (held, flagged).
    observer : str
        A registered estimator's name (:func:`vestim.estimators.names`), default the paper's SMO.
    options : optional
        The estimator's options (its type), before ``gains``; default its own.
    checks : str
        ``strict``, ``warn`` (default) or ``off``: what the consistency checks do
        (:func:`vestim.io.log_checks.check_consistency`).
    friction : {"known", "estimate"}, optional
        ``known``: the log's ``mu_*`` columns (or the vehicle's nominal friction);
        ``estimate``: adapted online from there (:mod:`vestim.estimators.friction`).  Default
        :data:`~vestim.estimators.friction.LOG_FRICTION_DEFAULT` (``known``).
    adaptation : FrictionAdaptation, optional
        The settings of ``estimate`` (a vehicle file's ``[friction]`` table), default their defaults.
    offsets : OffsetTracking, optional
        Estimate the sensor offsets online and remove them before the estimator
        (:mod:`vestim.estimators.offsets`; ``result.offsets``); default: not estimated.
    safety_net : {"on", "off"}
        ``on`` (default): after the estimator, the wheel speeds lead vx where the car rolls freely and vy goes towards 0
        where the kinematics contradict the model (:mod:`vestim.estimators.safety_net`; ``result.vx_source``,
        ``result.vy_weight``); ``off``: the estimator's estimate as it is.
    uncertainty : UncertaintyModel, optional
        The error model of the standard deviations (``result.std``: vx, vy, yaw rate, sideslip;
        :mod:`vestim.estimators.uncertainty`); default: its defaults.
    max_beta_std : float, optional
        [rad] Samples whose ``beta_std`` exceeds it get the status ``low-confidence``.

    Returns
    -------
    LogEstimate
        ``.result`` (an :class:`~vestim.estimators.base.EstimateResult` with ``status``) and
        ``.metrics`` against the reference, if the log has one.
    """
    if not isinstance(log, Log):
        log = Log.from_pandas(log)
    check_max_missing(max_missing)
    check_safety_net_mode(safety_net)
    check_max_beta_std(max_beta_std)
    estimator = get(observer, "estimator")
    mode = LOG_FRICTION_DEFAULT if friction is None else friction
    settings = adaptation_for(mode, adaptation)
    if settings is not None:
        estimator.check_adapts()
    check_consistency(log, vehicle, checks)
    signals = held_signals(log.columns, log.source, nominal_mu=vehicle.nominal_mu, max_missing=max_missing)
    chosen = estimator.pick_options(options, gains)
    if estimator.runner is None:
        rows = signals.rows()
        removed = remove_offsets(vehicle, offsets, log.columns["t"], rows)
        estimated = estimator.run(vehicle, log.columns["t"], rows, chosen, initial, settings)
        estimated = estimated if removed is None else dataclasses.replace(estimated, offsets=removed)
        if safety_net != SAFETY_NET_OFF:
            estimated = with_safety_net(vehicle, estimated, rows)
    else:
        estimated = estimate_in_parts(estimator, vehicle, log.columns["t"], signals, chosen, initial, friction=settings, offsets=offsets, safety_net=safety_net,
                                       uncertainty=uncertainty)  # fmt: skip
    result = dataclasses.replace(estimated, status=confidence_status(combined_status(signals.status, estimated.status), estimated.std, max_beta_std))
    return LogEstimate(result=result, metrics=reference_metrics(log, result), friction=mode)
