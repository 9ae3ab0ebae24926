"""Long time series made short enough to draw: the min/max envelope of equal buckets.

A 1 h drive at 1 kHz has 3.6 million samples per signal; a screen shows a few thousand.
Each bucket of consecutive samples keeps its smallest and its largest value, in the order
they occur, so that the drawn line covers exactly what the full line covers at screen
resolution (every peak stays), and every point drawn is a real sample.  The full data stay
in the job's CSV/Parquet files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Points per drawn trace, at most: 2 per bucket.
MAX_DISPLAY_POINTS = 3000


@dataclass(frozen=True)
class Buckets:
    """How a series of ``samples`` values is cut into buckets of ``size`` consecutive samples."""

    samples: int
    size: int  # samples per bucket; 1: not decimated

    @classmethod
    def for_length(cls, samples: int, max_points: int = MAX_DISPLAY_POINTS) -> "Buckets":
        """Buckets small enough that ``2 x count`` stays within ``max_points`` (none if the series already fits)."""
        if max_points < 2:
            raise ValueError("max_points must be at least 2")
        size = 1 if samples <= max_points else int(np.ceil(samples / (max_points // 2)))
        return cls(samples=samples, size=size)

    @property
    def decimated(self) -> bool:
        return self.size > 1

    @property
    def count(self) -> int:
        return int(np.ceil(self.samples / self.size)) if self.samples else 0

    def _extreme_indices(self, filled: np.ndarray, pick) -> np.ndarray:
        """Per bucket, the index (within it) that ``pick`` (np.argmin or np.argmax) chooses; the last bucket may be short."""
        full = self.samples // self.size
        indices = pick(filled[: full * self.size].reshape(full, self.size), axis=1)
        if full < self.count:
            indices = np.append(indices, pick(filled[full * self.size :]))
        return indices

    def envelope(self, t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Times and values of each bucket's minimum and maximum, in time order (NaN where a bucket has no finite value)."""
        t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
        if t.shape != (self.samples,) or values.shape != (self.samples,):
            raise ValueError(f"expected {self.samples} times and values, got {t.shape} and {values.shape}")
        if not self.decimated:
            return t, values
        finite = np.isfinite(values)
        low = self._extreme_indices(np.where(finite, values, np.inf), np.argmin)
        high = self._extreme_indices(np.where(finite, values, -np.inf), np.argmax)
        start = np.arange(self.count) * self.size
        index = np.stack([start + np.minimum(low, high), start + np.maximum(low, high)], axis=1).ravel()
        out_values = values[index]
        has_finite = finite[start + low]  # the smallest finite value, or no finite value at all
        out_values[~np.repeat(has_finite, 2)] = np.nan
        return t[index], out_values

    def worst(self, codes: np.ndarray) -> np.ndarray:
        """Each bucket's largest code (a status band shows the worst status of its bucket)."""
        codes = np.asarray(codes)
        if codes.shape != (self.samples,):
            raise ValueError(f"expected {self.samples} codes, got {codes.shape}")
        if not self.decimated:
            return codes
        return codes[self._extreme_indices(codes, np.argmax) + np.arange(self.count) * self.size]

    def starts(self, t: np.ndarray) -> np.ndarray:
        """The time of each bucket's first sample."""
        return np.asarray(t, dtype=float)[:: self.size]


__all__ = ["Buckets", "MAX_DISPLAY_POINTS"]
