"""A causal low-pass on the inertial signals before the estimators (the vehicle file's ``[prefilter]``).

A real car's accelerometers and gyro carry the body's vibration: on the Stanford drive the raw
ax and ay have a white-noise level of 0.52 and 0.87 m/s^2, five and nine times ESP-typical
(docs/real-data.md). The handling motion the estimators follow lies below about 3 Hz, so a
second-order Butterworth low-pass at :data:`DEFAULT_CUTOFF` (10 Hz) passes it (a group delay
of about 22 ms at low frequency) and removes most of the noise. It acts on ax, ay and the
yaw rate (:data:`PREFILTER_CHANNELS`); wheel speeds and steer are used as they come.

The filter is causal (it could run in the car), designed for the log's sample rate
(:func:`sample_rate`), in direct form II transposed, one sample at a time
(:func:`filter_signal`), so that a log filtered in parts is the whole log filtered. A
non-finite sample passes as NaN and leaves the filter's state as it was; after a gap of more
than :data:`GAP_STEPS` sample steps the filter restarts at the next sample's value.

``vestim fit-tyre`` chooses the filter (:func:`chosen_prefilter`) where the vehicle file has
none and the fit part's noise is :data:`NOISY_FACTOR` times ESP-typical or more, and writes the
noise the estimators then see (:func:`filtered_noise`) as ``[sensors]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from vestim.checks import is_number
from vestim.errors import InputError, ParameterError
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE, SensorNoise

#: The signals the prefilter smooths.
PREFILTER_CHANNELS = ("ax", "ay", "yaw_rate")
#: Cutoff [Hz] ``fit-tyre`` chooses: above the handling motion (< 3 Hz), below the body's vibration.
DEFAULT_CUTOFF = 10.0
#: Highest cutoff a ``[prefilter]`` table may give [Hz].
CUTOFF_LIMIT = 1000.0
#: The cutoff must lie below this fraction of the sample rate (Nyquist is 0.5).
CUTOFF_FRACTION = 0.4
#: A channel this many times noisier than ESP-typical makes ``fit-tyre`` choose the prefilter.
NOISY_FACTOR = 3.0
#: Sample steps whose median gives a log's sample rate (from its first samples).
RATE_STEPS = 256
#: A step longer than this many sample steps is a gap: the filter restarts after it.
GAP_STEPS = 5.0
#: A part of a log whose median step is off the first samples' by more than this fraction is refused.
RATE_TOLERANCE = 0.1
#: Samples of the impulse response summed for the white-noise gain (the filter has decayed long before).
IMPULSE_SAMPLES = 20_000


@dataclass(frozen=True)
class Prefilter:
    """The causal low-pass on ax, ay and yaw rate (the vehicle file's ``[prefilter]``)."""

    cutoff: float = DEFAULT_CUTOFF  # Hz, -3 dB frequency of the second-order Butterworth low-pass

    def __post_init__(self):
        if not (is_number(self.cutoff) and 0.0 < self.cutoff <= CUTOFF_LIMIT):
            raise ParameterError(f"prefilter.cutoff must be a frequency > 0 and <= {CUTOFF_LIMIT:g} Hz, got {self.cutoff!r}")
        object.__setattr__(self, "cutoff", float(self.cutoff))

    def fits(self, rate: float) -> bool:
        """Whether a log at ``rate`` [Hz] can take this cutoff: below :data:`CUTOFF_FRACTION` of the rate."""
        return math.isfinite(rate) and self.cutoff < CUTOFF_FRACTION * rate

    def coefficients(self, rate: float, source: str = "the log") -> tuple[np.ndarray, np.ndarray]:
        """``(b, a)`` of the filter at ``rate`` [Hz] (scipy's Butterworth design); refuses a cutoff too close to Nyquist (one line)."""
        from scipy.signal import butter

        if not self.fits(rate):
            raise InputError(
                f"{source}: [prefilter] cutoff {self.cutoff:g} Hz must be below {CUTOFF_FRACTION:g} x the sample rate ({rate:.4g} Hz): lower it or remove [prefilter]"
            )
        b, a = butter(2, self.cutoff / (0.5 * rate))
        return np.asarray(b, dtype=float), np.asarray(a, dtype=float)

    def noise_gain(self, rate: float, source: str = "the log") -> float:
        """Standard deviation out per standard deviation in, for white noise at ``rate`` [Hz]: ``sqrt(sum h_k^2)``."""
        b, a = self.coefficients(rate, source)
        impulse = np.zeros(IMPULSE_SAMPLES)
        impulse[1] = 1.0  # after one sample of zero: the filter starts at rest at 0
        response = np.empty(IMPULSE_SAMPLES)
        filter_signal(b, a, np.arange(IMPULSE_SAMPLES, dtype=float), impulse, 1.0, np.array([0.0, 0.0, math.nan]), response)
        return float(np.sqrt(np.sum(response[1:] * response[1:])))


def sample_rate(t: np.ndarray) -> float:
    """A log's sample rate [Hz]: one over the median of its first :data:`RATE_STEPS` steps (NaN if it has none)."""
    steps = np.diff(np.asarray(t[: RATE_STEPS + 1], dtype=float))
    steps = steps[np.isfinite(steps) & (steps > 0)]
    return 1.0 / float(np.median(steps)) if steps.size else math.nan


@njit(cache=True)
def filter_signal(b, a, t, values, step, state, out):
    """``values`` low-passed into ``out``, one sample at a time (direct form II transposed); ``state`` carried.

    ``state`` = ``[z1, z2, time of the last finite sample]`` (NaN time: not started) is
    updated, so that the next part continues the filter. ``step`` [s] is the nominal sample
    step: after a gap of more than ``GAP_STEPS`` steps, and at the first sample, the filter
    starts at rest at the sample's value. A non-finite value (or time) gives NaN and leaves
    the state as it was.
    """
    for k in range(values.shape[0]):
        x = values[k]
        if not (math.isfinite(x) and math.isfinite(t[k])):
            out[k] = math.nan
            continue
        if math.isnan(state[2]) or t[k] - state[2] > GAP_STEPS * step:  # at rest at x: y = x
            state[1] = (b[2] - a[2]) * x
            state[0] = (b[1] - a[1]) * x + state[1]
        y = b[0] * x + state[0]  # y = b0 x + z1
        state[0] = b[1] * x - a[1] * y + state[1]  # z1 = b1 x - a1 y + z2
        state[1] = b[2] * x - a[2] * y  # z2 = b2 x - a2 y
        state[2] = t[k]
        out[k] = y


class PrefilterRun:
    """A prefilter running over a log in order, part by part (a part of one sample streams it).

    ``PrefilterRun(Prefilter(10.0), rate=100.0)``, then ``run.apply(t, {"ax": ..., "ay": ...,
    "yaw_rate": ...})`` for each part: the filtered arrays of the channels of
    :data:`PREFILTER_CHANNELS` given (others are not returned), each filter's state carried to
    the next part, so that parts give what the whole log gives.
    """

    def __init__(self, prefilter: Prefilter, rate: float, source: str = "the log"):
        if not isinstance(prefilter, Prefilter):
            raise TypeError(f"prefilter must be a vestim Prefilter, got {type(prefilter).__name__}")
        self.prefilter, self.rate = prefilter, float(rate)
        self._b, self._a = prefilter.coefficients(self.rate, source)
        self._states = {channel: np.array([0.0, 0.0, math.nan]) for channel in PREFILTER_CHANNELS}

    def apply(self, t, columns: dict, source: str = "the log", first_row: int = 0) -> dict:
        """The part's filtered channels (float64 arrays): ``t`` [s] its times, ``columns`` channel -> values.

        A part of more than :data:`RATE_STEPS` steps whose median step is not the filter's
        (within :data:`RATE_TOLERANCE`) is refused in one line naming ``source`` and the row
        (``first_row`` is the part's, 0 = the first data row) where the step changes: the
        filter was designed for another rate.
        """
        t = np.ascontiguousarray(t, dtype=float)
        steps = np.diff(t)
        usable = steps[np.isfinite(steps) & (steps > 0)]
        if usable.size > RATE_STEPS and abs(float(np.median(usable)) * self.rate - 1.0) > RATE_TOLERANCE:
            off = np.flatnonzero(np.abs(steps * self.rate - 1.0) > RATE_TOLERANCE)  # the first step off the filter's (not NaN)
            raise InputError(
                f"{source}: row {first_row + int(off[0]) + 2}: the sample rate changes from {self.rate:.4g} Hz (the first samples) to "
                f"{1.0 / float(np.median(usable)):.4g} Hz: the [prefilter] needs a steady rate (resample the log, or remove [prefilter])"
            )
        filtered = {}
        for channel in PREFILTER_CHANNELS:
            if channel in columns:
                filtered[channel] = np.empty(t.size)
                filter_signal(self._b, self._a, t, np.ascontiguousarray(columns[channel], dtype=float), 1.0 / self.rate, self._states[channel], filtered[channel])
        return filtered


def chosen_prefilter(noise: SensorNoise, rate: float) -> Prefilter | None:
    """The prefilter ``fit-tyre`` writes for sensors of ``noise`` at ``rate`` [Hz], or None.

    :data:`DEFAULT_CUTOFF` where ax, ay or the yaw rate is :data:`NOISY_FACTOR` times noisier
    than ESP-typical or more and the rate allows it; else none.
    """
    noisy = any(getattr(noise, channel) >= NOISY_FACTOR * getattr(ESP_SENSOR_NOISE, channel) for channel in PREFILTER_CHANNELS)
    chosen = Prefilter(DEFAULT_CUTOFF)
    return chosen if noisy and chosen.fits(rate) else None


def filtered_noise(noise: SensorNoise, prefilter: Prefilter | None, rate: float, source: str = "the log") -> SensorNoise:
    """The noise the estimators see behind ``prefilter``: the filtered channels' levels times its white-noise gain."""
    if prefilter is None:
        return noise
    gain = prefilter.noise_gain(rate, source)
    return noise.replace(**{channel: getattr(noise, channel) * gain for channel in PREFILTER_CHANNELS})


__all__ = ["DEFAULT_CUTOFF", "PREFILTER_CHANNELS", "Prefilter", "PrefilterRun", "chosen_prefilter", "filter_signal", "filtered_noise", "sample_rate"]
