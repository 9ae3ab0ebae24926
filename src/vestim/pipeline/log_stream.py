"""A log through an estimator a part at a time, in two passes: the memory is a part's, whatever the log's length.

A long log (hours at 1 kHz) does not fit in memory as columns, nor its estimate as a table.
:func:`estimate_parts` reads it twice from its source (a callable that gives the parts again,
:func:`vestim.pipeline.sources.log_parts`):

1. **the scan** (:func:`scan_log`): every part checked (:func:`vestim.io.logs.check_log_part`,
   time increasing across the parts too), the samples each signal misses, its first valid
   value, the evenly spaced samples of the consistency checks
   (:class:`vestim.io.log_checks.CheckSample`) and the first samples of the noise check;
2. **the estimate**: each part's missing samples held (:class:`vestim.pipeline.rows.SignalHolder`,
   the last valid value carried over), its sensor offsets removed, the estimator's runner
   advanced over it (its state carried over), and its estimate handed to ``write`` and scored
   against the reference as it goes (:class:`ErrorSums`).

Nothing is written before the scan has passed, so a bad log leaves no partial output.  The
estimate equals the whole log's at once bit for bit (tests/pipeline/test_log_stream.py).
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from vestim.errors import InputError, VestimWarning, shown
from vestim.estimators.base import EstimateArrays, default_initial
from vestim.estimators.friction import FRICTION_ADAPTING, FRICTION_ESTIMATE_MODE, FRICTION_LABELS, LOG_FRICTION_DEFAULT, adaptation_for
from vestim.estimators.offsets import OFFSET_COUNT, OffsetCompensator
from vestim.estimators.uncertainty import UncertaintyTracker, check_max_beta_std, confidence_status
from vestim.estimators.safety_net import SAFETY_NET_DEFAULT, SAFETY_NET_OFF, SAFETY_NET_ON, NetOutputs, NetTally, SafetyNet, check_safety_net_mode
from vestim.io.log_checks import CheckSample, check_consistency
from vestim.io.logs import PART_SAMPLES, check_log_part
from vestim.pipeline.rows import SIGNAL_COLUMNS, SignalHolder, check_max_missing, check_missing, combined_status, first_valid_values

#: The noise check (:func:`vestim.physics.sensor_noise.noisier_than_assumed`) reads a log's first this many samples.
NOISE_HEAD_SAMPLES = 200_000
#: The channels the noise check reads.
NOISE_CHANNELS = ("ax", "ay", "yaw_rate")


@dataclass
class LogScan:
    """What the first pass over a log found: its length, what it misses, and the samples the checks read."""

    source: str
    count: int = 0  # samples
    first_time: float = math.nan  # s
    last_time: float = math.nan  # s
    columns: set = field(default_factory=set)  # the signals the log has
    first_valid: dict = field(default_factory=dict)  # signal -> its first finite value (NaN while none)
    missing: dict = field(default_factory=dict)  # signal -> samples it misses
    any_missing: int = 0  # samples that miss one signal or more
    sample: CheckSample | None = None  # the consistency checks' samples
    noise_head: dict = field(default_factory=dict)  # channel (and "t") -> its first NOISE_HEAD_SAMPLES samples
    finite_reference: dict = field(default_factory=dict)  # reference column (vx, vy) -> its finite samples

    @property
    def has_reference(self) -> bool:
        return "vx" in self.columns or "vy" in self.columns

    @property
    def duration(self) -> float:
        return self.last_time - self.first_time


def _keep_head(head: dict, columns: dict) -> bool:
    """Append to ``head`` (channel -> list of arrays) what ``columns`` has of each channel's first :data:`NOISE_HEAD_SAMPLES`; true once all are full."""
    full = True
    for channel, kept in head.items():
        room = NOISE_HEAD_SAMPLES - sum(piece.size for piece in kept)
        if channel in columns and room > 0:
            kept.append(np.array(columns[channel][:room]))
            full &= kept[-1].size == room
    return full


def noise_head(parts) -> dict:
    """The first :data:`NOISE_HEAD_SAMPLES` samples of each noise channel and of ``t`` in a log's parts (reads no further than that)."""
    head = {channel: [] for channel in ("t", *NOISE_CHANNELS)}
    for part in parts:
        if _keep_head(head, part.columns):
            break
    return {channel: np.concatenate(kept) for channel, kept in head.items() if kept}


def scan_log(parts, source: str) -> LogScan:
    """The first pass: check every part of a log (an iterable of :class:`~vestim.io.logs.Log` parts) and gather what the second needs."""
    scan = LogScan(source=source, sample=CheckSample(source))
    head = {channel: [] for channel in ("t", *NOISE_CHANNELS)}
    for part in parts:
        t = part.columns["t"]
        if t.size == 0:
            continue
        check_log_part(part, None if scan.count == 0 else scan.last_time)
        scan.columns |= set(part.columns)
        any_missing = np.zeros(t.size, dtype=bool)
        for signal in SIGNAL_COLUMNS:
            if signal in part.columns:
                absent = ~np.isfinite(part.columns[signal])
                scan.missing[signal] = scan.missing.get(signal, 0) + int(np.count_nonzero(absent))
                any_missing |= absent
        scan.any_missing += int(np.count_nonzero(any_missing))
        for signal, value in first_valid_values(part.columns).items():  # NaN until a part has a valid sample
            if not np.isfinite(scan.first_valid.get(signal, math.nan)):
                scan.first_valid[signal] = value
        for name, count in finite_counts(part.columns).items():
            scan.finite_reference[name] = scan.finite_reference.get(name, 0) + count
        scan.sample.add(part.columns)
        _keep_head(head, part.columns)
        scan.first_time = float(t[0]) if scan.count == 0 else scan.first_time
        scan.last_time, scan.count = float(t[-1]), scan.count + int(t.size)
    if scan.count == 0:
        raise InputError(f"{shown(source)}: no data rows")
    if scan.count < 2:
        raise InputError(f"{shown(source)}: a log needs at least two samples, got {scan.count}")
    scan.sample.finish()
    scan.noise_head = {channel: np.concatenate(kept) for channel, kept in head.items() if kept}
    return scan


#: The reference columns a log's estimate is scored against.
REFERENCE_COLUMNS = ("vx", "vy")


def finite_counts(columns: dict) -> dict:
    """The finite samples of each reference column (:data:`REFERENCE_COLUMNS`) that ``columns`` has."""
    return {name: int(np.count_nonzero(np.isfinite(columns[name]))) for name in REFERENCE_COLUMNS if name in columns}


class ErrorSums:
    """RMSE and largest error of the estimate against a log's reference, summed a part at a time (where the reference is finite)."""

    def __init__(self, names: list[str]):
        self._sums = {name: [0.0, 0, 0.0] for name in names}  # sum of squares, samples, max |error|

    @classmethod
    def for_reference(cls, source: str, finite: dict) -> "ErrorSums | None":
        """For a log whose reference columns have ``finite`` samples (:func:`finite_counts` of the whole log); None without a reference.

        A reference column without a finite sample is no reference: one warning says so, and
        the estimate is not scored against it (nor the sideslip).
        """
        names = [name for name in REFERENCE_COLUMNS if finite.get(name, 0) > 0]
        empty = [name for name in REFERENCE_COLUMNS if finite.get(name) == 0]
        if empty:
            which = f"column '{empty[0]}' has no finite value: the estimate is not scored against it" if len(empty) == 1 else (
                "columns " + " and ".join(f"'{name}'" for name in empty) + " have no finite value: the estimate is not scored against them")
            warnings.warn(f"{shown(source)}: reference {which}", VestimWarning, stacklevel=3)
        return None if not names else cls(names + (["beta"] if len(names) == 2 else []))

    def add(self, reference: dict, result) -> None:
        """A part's errors (``reference``: its columns; ``result``: its EstimateResult)."""
        for name, sums in self._sums.items():
            if name == "beta":
                error = result.sideslip - np.arctan2(reference["vy"], reference["vx"])
            else:
                error = getattr(result, name) - reference[name]
            error = error[np.isfinite(error)]
            if error.size:
                with np.errstate(over="ignore"):  # a sum beyond float range is inf: metrics() gives None for it
                    sums[0] += float(np.sum(error**2))
                sums[1] += int(error.size)
                sums[2] = max(sums[2], float(np.max(np.abs(error))))

    def metrics(self, samples: int) -> dict:
        """As :func:`vestim.pipeline.log_estimate.reference_metrics`: ``samples``, ``rmse`` and ``max_abs_error`` per state.

        None for a state without a scored sample, or whose error does not fit a float (an
        estimate that diverged): every number is finite, as JSON needs.
        """
        rmse = {name: _finite_or_none(math.sqrt(total / count) if count else None) for name, (total, count, _) in self._sums.items()}
        worst = {name: _finite_or_none(largest if count else None) for name, (_, count, largest) in self._sums.items()}
        return {"samples": samples, "rmse": rmse, "max_abs_error": worst}


def _finite_or_none(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


class PartEstimator:
    """An estimator advanced over consecutive parts of a log (:meth:`estimate`), its state and the offsets' carried over.

    ``safety_net``: ``on`` applies the safety net after the estimator (the wheel speeds lead vx
    at free rolling, vy towards 0 where the kinematics contradict the model:
    :mod:`vestim.estimators.safety_net`); ``off``
    (the default here) leaves the estimator's estimate.  ``uncertainty``: the vehicle file's
    :class:`~vestim.physics.uncertainty.UncertaintyModel` (None: the defaults), the standard
    deviations' error model (:mod:`vestim.estimators.uncertainty`).
    """

    def __init__(self, estimator, vehicle, options, initial, friction=None, offsets=None, safety_net: str = SAFETY_NET_OFF, uncertainty=None):
        self.name = estimator.name
        self._net = SafetyNet(vehicle) if check_safety_net_mode(safety_net) == SAFETY_NET_ON else None
        self._uncertainty = UncertaintyTracker(vehicle, uncertainty)
        self._make = lambda start: estimator.runner(vehicle, options, start) if friction is None else estimator.runner(vehicle, options, start, friction)
        if friction is not None:
            estimator.check_adapts()
        self._initial, self._wheel_radius, self._runner = initial, vehicle.wheel_radius, None
        self._compensator = None if offsets is None else OffsetCompensator(vehicle, offsets)

    @property
    def removes_offsets(self) -> bool:
        return self._compensator is not None

    @property
    def has_safety_net(self) -> bool:
        """The safety net follows the estimator (``safety_net="on"``)."""
        return self._net is not None

    def estimate(self, times: np.ndarray, rows: np.ndarray, next_time: float = math.nan):
        """The EstimateResult of the next part (``rows`` its measurement rows, changed in place by the offsets; ``next_time`` the time after it)."""
        arrays = EstimateArrays.empty(times.size)
        removed = np.empty((times.size, OFFSET_COUNT)) if self.removes_offsets else None
        net = NetOutputs.empty(times.size) if self.has_safety_net else None
        self.estimate_into(times, rows, arrays, removed, next_time, net)
        return self.result_of(arrays, times, removed, net)

    def result_of(self, arrays: EstimateArrays, times: np.ndarray, removed: np.ndarray | None, net: NetOutputs | None):
        """The EstimateResult of what :meth:`estimate_into` wrote."""
        return dataclasses.replace(arrays.result(self.name, times), offsets=removed, **({} if net is None else net.fields()))

    def estimate_into(self, times: np.ndarray, rows: np.ndarray, arrays: EstimateArrays, removed: np.ndarray | None, next_time: float = math.nan,
                      net: NetOutputs | None = None) -> None:  # fmt: skip
        """:meth:`estimate` into ``arrays`` (the offsets removed into ``removed``, (n, 4), where they are estimated; the safety net's per-sample outputs into ``net``, where it is on)."""
        if self._runner is None:  # as the batch API: from the log's first complete sample (held signals: its first)
            self._runner = self._make(default_initial(rows[:1], self._wheel_radius) if self._initial is None else self._initial)
        if self._compensator is not None:
            self._compensator.compensate(times, rows, removed)
        self._runner.run(times, rows, arrays, next_time)
        self._uncertainty.apply(times, rows, arrays)
        if self._net is not None:
            self._net.apply(times, rows, arrays.estimate, net, arrays.std)


@dataclass(frozen=True)
class StreamedEstimate:
    """What estimating a log a part at a time gave, besides the parts handed to ``write``."""

    samples: int
    duration: float  # s
    status_counts: dict  # status label -> samples
    metrics: dict | None  # against the reference, if the log has one
    friction: str  # "known" or "estimate"
    last_mu: np.ndarray | None  # the friction used per wheel at the last sample
    adapting: float  # the fraction of samples whose friction was adapting
    last_offsets: np.ndarray | None  # the sensor offsets removed at the last sample (4,)
    seconds: float  # in the estimator and the offsets (not the reading, the holding or the writing)
    scan: LogScan
    net: NetTally  # how the safety net led (nothing counted without it)


#: A log of at most this many samples (one part) is read once: the scan's parts are kept for the estimate.
REPLAY_SAMPLES = PART_SAMPLES


class _Replay:
    """The scan's parts, kept for the second pass while the log is short (:data:`REPLAY_SAMPLES`): a fleet's short logs are read once."""

    def __init__(self):
        self.parts = []  # None once the log is longer than REPLAY_SAMPLES

    def keeping(self, parts):
        held = 0
        for part in parts:
            if self.parts is not None:
                held += part.columns["t"].size
                if held <= REPLAY_SAMPLES:
                    self.parts.append(part)
                else:
                    self.parts = None
            yield part


def _with_following(parts):
    """(part, the next part or None) over an iterable of parts with samples."""
    iterator = (part for part in parts if part.columns["t"].size)
    current = next(iterator, None)
    while current is not None:
        following = next(iterator, None)
        yield current, following
        current = following


def estimate_parts(open_parts, source: str, estimator, vehicle, options=None, initial=None, max_missing: float = 1.0, checks: str = "warn",
                   friction: str | None = None, adaptation=None, offsets=None, write=None, scanned=None, safety_net: str = SAFETY_NET_DEFAULT,
                   uncertainty=None, max_beta_std: float | None = None) -> StreamedEstimate:  # fmt: skip
    """Estimate a log given by ``open_parts()`` (called twice: it gives the parts again) a part at a time.

    ``estimator``: a registry record with a runner; ``options``: its options (picked); ``friction``:
    ``known``, ``estimate`` or None (:data:`~vestim.estimators.friction.LOG_FRICTION_DEFAULT`); ``adaptation``: the
    FrictionAdaptation settings of ``estimate`` (None: their defaults); ``offsets``: an
    OffsetTracking or None; ``safety_net``: ``on`` (default) or ``off``
    (:mod:`vestim.estimators.safety_net`); ``write(result)``: takes each part's EstimateResult (its ``status``
    joined with the held signals'); ``scanned(scan)``: called after the scan, before any estimate
    (the caller's own checks on the :class:`LogScan`); ``uncertainty``: the UncertaintyModel of the
    ``*_std`` columns (None: the defaults); ``max_beta_std`` [rad]: samples whose ``beta_std`` exceeds
    it get the status ``low-confidence`` (None: none).
    """
    check_max_missing(max_missing)
    check_safety_net_mode(safety_net)
    check_max_beta_std(max_beta_std)
    if friction == FRICTION_ESTIMATE_MODE:  # before a long log is read
        estimator.check_adapts()
    replay = _Replay()
    scan = scan_log(replay.keeping(open_parts()), source)
    mode = LOG_FRICTION_DEFAULT if friction is None else friction
    settings = adaptation_for(mode, adaptation)
    check_consistency(scan.sample, vehicle, checks)
    holder = SignalHolder(scan.first_valid, source, nominal_mu=vehicle.nominal_mu)  # a signal without a valid sample, before the fraction
    check_missing(scan.missing, scan.any_missing, scan.count, source, max_missing)
    if scanned is not None:
        scanned(scan)
    stepper = PartEstimator(estimator, vehicle, options, initial, settings, offsets, safety_net, uncertainty)
    errors = ErrorSums.for_reference(source, scan.finite_reference)
    counts, adapting, last, seconds, tally = {}, 0, None, 0.0, NetTally()
    for part, following in _with_following(replay.parts if replay.parts is not None else open_parts()):
        signals = holder.part(part.columns)
        times, rows = np.ascontiguousarray(part.columns["t"], dtype=float), signals.rows()
        started = time.perf_counter()
        result = stepper.estimate(times, rows, math.nan if following is None else float(following.columns["t"][0]))
        seconds += time.perf_counter() - started
        result = dataclasses.replace(result, status=confidence_status(combined_status(signals.status, result.status), result.std, max_beta_std))
        for label, count in status_counts(result.status).items():
            counts[label] = counts.get(label, 0) + count
        adapting += int(np.count_nonzero(np.asarray(result.friction) == FRICTION_LABELS[FRICTION_ADAPTING]))
        tally.add(result)
        if errors is not None:
            errors.add(part.columns, result)
        if write is not None:
            write(result)
        last = result
    return StreamedEstimate(
        samples=scan.count, duration=scan.duration, status_counts=counts, metrics=None if errors is None else errors.metrics(scan.count),
        friction=mode, last_mu=None if last.mu is None else last.mu[-1].copy(), adapting=adapting / scan.count,
        last_offsets=None if last.offsets is None else last.offsets[-1].copy(), seconds=seconds, scan=scan, net=tally,
    )  # fmt: skip


def status_counts(status) -> dict:
    """Samples per status label (labels that occur only) of a status column: array, Series or Categorical."""
    import pandas as pd

    counts = pd.Series(status).astype(str).value_counts(sort=False)
    return {str(label): int(count) for label, count in counts.items() if count}


__all__ = ["REFERENCE_COLUMNS", "ErrorSums", "finite_counts", "LogScan", "PartEstimator", "StreamedEstimate", "estimate_parts", "scan_log", "status_counts"]
