"""Signals at their own rates, put on one time base.

A CAN log, a ROS 2 bag or an MCAP file gives each signal with its own timestamps (wheel speeds
at 50 Hz, the IMU at 100 Hz, a message now and then); so does a table whose rows carry only the
signals sampled then (a column map's ``[log] layout = "union"``).  :func:`align` puts them on
one time base, the way docs/logs.md ("Signals at different rates") states it:

- each signal's timestamps are first moved earlier by its ``delay`` (a column map's
  ``[columns.<signal>] delay``: CAN frames that reach the logger 40 ms after the IMU's
  samples have ``delay = 0.04``);
- the time base is the timestamps of the fastest of ax, ay and the yaw rate (the IMU), or a
  uniform grid at the column map's ``[log] rate``; it spans only the times every required
  signal covers: nothing is extrapolated before a signal's first sample or after its last;
- ``method = "linear"`` (the default, for continuous signals) interpolates between the samples
  on either side of each time: offline, it reads the sample after the time, at most one of the
  signal's periods ahead; ``method = "hold"`` takes the last sample at or before each time (strictly
  causal: what a controller on the car would have; a CAN state, or to reproduce the car's own view);
- where a signal has a gap of more than :data:`GAP_PERIODS` of its median period, the times
  inside it are missing (NaN): the estimators hold them and flag them, as any missing sample.
"""

from __future__ import annotations

import numpy as np

from vestim.errors import InputError, shown

#: A signal's samples further apart than this many of its median periods leave the times between them missing.
GAP_PERIODS = 5.0
#: The signals whose fastest gives the time base when no rate is set (the IMU's).
BASE_SIGNALS = ("ax", "ay", "yaw_rate")


def align(series: dict, methods: dict, delays: dict, required: tuple, rate: float | None, source: str) -> tuple[np.ndarray, dict]:
    """``(time, columns)``: every signal of ``series`` on one time base (the module docstring).

    Parameters
    ----------
    series : dict
        Signal name -> ``(times [s], values)``, each an array in SI units.
    methods, delays : dict
        Signal name -> ``"linear"`` or ``"hold"``; signal name -> [s] to move its times earlier by.
    required : tuple
        The signals the time base must lie within (every one present in ``series``).
    rate : float or None
        [Hz] a uniform time base; None: the timestamps of the fastest of :data:`BASE_SIGNALS`.
    source : str
        The log, for the messages.
    """
    moved = {name: _ordered(name, times - delays.get(name, 0.0), values, source) for name, (times, values) in series.items()}
    start = max(moved[name][0][0] for name in required)
    end = min(moved[name][0][-1] for name in required)
    if not end > start:
        raise InputError(f"{shown(source)}: the signals' times do not overlap (after their delays): no common time to estimate on")
    if rate is None:
        candidates = [name for name in BASE_SIGNALS if name in moved] or list(required)
        fastest = max(candidates, key=lambda name: moved[name][0].size)
        base = moved[fastest][0]
        base = base[(base >= start) & (base <= end)]
    else:
        base = start + np.arange(int(np.floor((end - start) * rate + 1e-9)) + 1) / rate
    columns = {name: _on_base(base, times, values, methods.get(name, "linear")) for name, (times, values) in moved.items()}
    return base, columns


def _ordered(name: str, times: np.ndarray, values: np.ndarray, source: str) -> tuple[np.ndarray, np.ndarray]:
    """A signal's finite samples in time order (a repeated time keeps its last sample)."""
    keep = np.isfinite(times) & np.isfinite(values)
    times, values = times[keep], values[keep]
    if times.size == 0:
        raise InputError(f"{shown(source)}: signal '{shown(name)}' has no samples")
    order = np.argsort(times, kind="stable")
    times, values = times[order], values[order]
    last = np.append(np.diff(times) > 0, True)
    return times[last], values[last]


def _on_base(base: np.ndarray, times: np.ndarray, values: np.ndarray, method: str) -> np.ndarray:
    """One signal's values at the times ``base`` (NaN outside its samples and inside its gaps)."""
    if times.size == 1:
        return np.where(base == times[0], values[0], np.nan)
    gap = GAP_PERIODS * float(np.median(np.diff(times)))
    after = np.searchsorted(times, base, side="right")  # the first sample after each time
    before = after - 1  # the last at or before it
    inside = (before >= 0) & (base <= times[-1])
    previous = np.clip(before, 0, times.size - 1)
    if method == "hold":
        result = values[previous].astype(float)
        result[~inside | (base - times[previous] > gap)] = np.nan
        return result
    following = np.clip(after, 0, times.size - 1)
    result = np.interp(base, times, values)
    exact = inside & (times[previous] == base)
    spans = times[following] - times[previous]
    result[~inside | (~exact & (spans > gap))] = np.nan
    return result


def lag(t: np.ndarray, reference: np.ndarray, lagging: np.ndarray, largest: float) -> tuple[float, float]:
    """``(delay [s], correlation)``: how late ``lagging`` is against ``reference`` (both on the times ``t``), within +-``largest``.

    The peak of their normalised cross-correlation (both with their means removed), refined to
    a fraction of a sample by a parabola through the peak and its neighbours.  NaN where
    either is missing is left out.  A positive delay: ``lagging`` shows what ``reference`` showed
    that long before.
    """
    step = float(np.median(np.diff(t)))
    present_a, present_b = np.isfinite(reference), np.isfinite(lagging)
    a = np.where(present_a, reference - np.mean(reference[present_a]), 0.0)
    b = np.where(present_b, lagging - np.mean(lagging[present_b]), 0.0)
    shifts = np.arange(-int(round(largest / step)), int(round(largest / step)) + 1)
    scores = np.empty(shifts.size)
    for index, shift in enumerate(shifts):  # b(t + shift) against a(t), over the pairs where both are present
        cut = (slice(0, a.size - shift), slice(shift, None)) if shift >= 0 else (slice(-shift, None), slice(0, b.size + shift))
        both = present_a[cut[0]] & present_b[cut[1]]
        x, y = a[cut[0]] * both, b[cut[1]] * both
        norm = np.sqrt(np.dot(x, x) * np.dot(y, y))
        scores[index] = np.dot(x, y) / norm if norm > 0 else 0.0
    peak = int(np.argmax(scores))
    offset = 0.0
    if 0 < peak < shifts.size - 1:
        left, centre, right = scores[peak - 1 : peak + 2]
        curvature = left - 2.0 * centre + right
        offset = 0.5 * (left - right) / curvature if curvature < 0 else 0.0
    return float((shifts[peak] + offset) * step), float(scores[peak])


__all__ = ["BASE_SIGNALS", "GAP_PERIODS", "align", "lag"]
