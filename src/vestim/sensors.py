"""Sensor models: what real ESP sensors add to the ideal signals (seeded, reproducible).

So far: white Gaussian noise per channel.  ``esp`` gives the default levels
(ax, ay 0.1 m/s^2; yaw rate 0.005 rad/s; wheel speeds 0.1 rad/s; steer 0.002 rad).
A sensor file (TOML) sets them per channel::

    seed = 7
    [noise]            # standard deviations, SI
    ax = 0.1
    yaw_rate = 0.005
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vestim.errors import InputError
from vestim.model import WHEELS
from vestim.tomlfile import read_toml

#: Channels a sensor model acts on.
CHANNELS = ("ax", "ay", "yaw_rate", "steer") + tuple(f"omega_{w}" for w in WHEELS)
#: ESP-like noise levels (standard deviations, SI).
ESP_NOISE = {"ax": 0.1, "ay": 0.1, "yaw_rate": 0.005, "steer": 0.002, **{f"omega_{w}": 0.1 for w in WHEELS}}
#: Default seed of the noise.
DEFAULT_SEED = 0


@dataclass(frozen=True)
class SensorModel:
    """White noise per channel (standard deviation, SI units), seeded."""

    noise: dict = field(default_factory=dict)  # channel -> sigma
    seed: int = DEFAULT_SEED
    name: str = "custom"

    def __post_init__(self):
        for channel, sigma in self.noise.items():
            if channel not in CHANNELS:
                raise InputError(f"sensor model: unknown channel '{channel}' (known: {', '.join(CHANNELS)})")
            if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not math.isfinite(sigma) or sigma < 0:
                raise InputError(f"sensor model: noise.{channel} must be a number >= 0, got {sigma!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"sensor model: seed must be an integer >= 0, got {self.seed!r}")

    def apply(self, columns: dict) -> dict:
        """A copy of ``columns`` (name -> array) with the noise added to the sensor channels."""
        rng = np.random.default_rng(self.seed)
        noisy = dict(columns)
        for channel in CHANNELS:  # fixed order: the same seed gives the same noise per channel
            sigma = self.noise.get(channel, 0.0)
            draw = rng.standard_normal(len(columns["t"]))
            if sigma > 0 and channel in columns:
                noisy[channel] = columns[channel] + sigma * draw
        return noisy


def esp(seed: int = DEFAULT_SEED) -> SensorModel:
    """The ESP-like default noise levels."""
    return SensorModel(noise=dict(ESP_NOISE), seed=seed, name="esp")


def load_sensors(spec: str | Path) -> SensorModel:
    """``"esp"`` or a sensor file (TOML: ``seed`` and a ``[noise]`` table)."""
    if str(spec) == "esp":
        return esp()
    path = Path(spec)
    data = read_toml(path, "sensor file")
    unknown = sorted(set(data) - {"seed", "noise"})
    if unknown:
        raise InputError(f"{path}: unknown table or key '{unknown[0]}'")
    noise = data.get("noise", {})
    if not isinstance(noise, dict):
        raise InputError(f"{path}: 'noise' must be a table")
    try:
        return SensorModel(noise=noise, seed=data.get("seed", DEFAULT_SEED), name=path.stem)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
