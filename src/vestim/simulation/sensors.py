"""Sensor models: what real ESP sensors add to the ideal signals (seeded, reproducible).

Per channel, applied in this order: a delay, a constant bias, white Gaussian noise,
quantisation; then dropouts (NaN runs), a stuck sensor (frozen from a time on) and a dead
one (reads 0 from a time on).  ``esp`` gives the default noise levels (ax, ay 0.1 m/s^2;
yaw rate 0.005 rad/s; wheel speeds 0.1 rad/s; steer 0.002 rad).  A sensor file (TOML)::

    seed = 7
    [noise]            # standard deviations, SI
    ax = 0.1
    yaw_rate = 0.005
    [bias]             # constant offsets, SI
    ax = 0.05
    [quantization]     # steps, SI
    steer = 0.001
    [delay]            # s
    yaw_rate = 0.02
    [[dropout]]        # NaN on [start, end) s, on the listed channels (default: all)
    start = 5.0
    end = 5.2
    channels = ["ax", "ay"]
    [stuck]            # from this time [s] the reading stays frozen
    omega_rl = 3.0
    [dead]             # from this time [s] the sensor reads 0
    omega_fl = 6.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vestim.checks import first_unknown, is_number, read_toml
from vestim.errors import InputError
from vestim.layout import SENSOR_CHANNELS, WHEELS
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE

#: ESP-like noise levels (standard deviations, SI): the vehicle file's default ``[sensors]`` levels, per channel.
ESP_NOISE = {
    "ax": ESP_SENSOR_NOISE.ax, "ay": ESP_SENSOR_NOISE.ay, "yaw_rate": ESP_SENSOR_NOISE.yaw_rate, "steer": ESP_SENSOR_NOISE.steer,
    **{f"omega_{w}": ESP_SENSOR_NOISE.wheel_speed for w in WHEELS},
}  # fmt: skip
#: Default seed of the noise.
DEFAULT_SEED = 0


def _number(value, where: str, minimum: float | None = None) -> float:
    if not is_number(value) or (minimum is not None and value < minimum):
        bound = "" if minimum is None else f" >= {minimum:g}"
        raise InputError(f"sensor model: {where} must be a number{bound}, got {value!r}")
    return float(value)


def _channels(table: dict, where: str, minimum: float | None = None) -> dict:
    if not isinstance(table, dict):
        raise InputError(f"sensor model: '{where}' must be a table of channels")
    for channel in table:
        if channel not in SENSOR_CHANNELS:
            raise InputError(f"sensor model: {where}.{channel}: unknown channel (known: {', '.join(SENSOR_CHANNELS)})")
    return {channel: _number(value, f"{where}.{channel}", minimum) for channel, value in table.items()}


@dataclass(frozen=True)
class SensorModel:
    """Sensor faults per channel (SI units), seeded: delay, bias, noise, quantisation, dropouts, stuck, dead."""

    noise: dict = field(default_factory=dict)  # channel -> standard deviation
    seed: int = DEFAULT_SEED
    name: str = "custom"
    bias: dict = field(default_factory=dict)  # channel -> constant offset
    quantization: dict = field(default_factory=dict)  # channel -> step
    delay: dict = field(default_factory=dict)  # channel -> s
    dropouts: tuple = ()  # ((start s, end s, channels tuple), ...)
    stuck: dict = field(default_factory=dict)  # channel -> time from which the reading is frozen [s]
    dead: dict = field(default_factory=dict)  # channel -> time from which the sensor reads 0 [s]

    def __post_init__(self):
        object.__setattr__(self, "noise", _channels(self.noise, "noise", 0.0))
        object.__setattr__(self, "bias", _channels(self.bias, "bias"))
        quantization = _channels(self.quantization, "quantization", 0.0)
        object.__setattr__(self, "quantization", quantization)
        object.__setattr__(self, "delay", _channels(self.delay, "delay", 0.0))
        object.__setattr__(self, "stuck", _channels(self.stuck, "stuck"))
        object.__setattr__(self, "dead", _channels(self.dead, "dead"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"sensor model: seed must be an integer >= 0, got {self.seed!r}")
        dropouts = []
        for index, dropout in enumerate(self.dropouts):
            start, end, channels = dropout
            start = _number(start, f"dropout[{index}].start")
            end = _number(end, f"dropout[{index}].end")
            if not end > start:
                raise InputError(f"sensor model: dropout[{index}]: end must be after start")
            channels = tuple(SENSOR_CHANNELS if channels is None else channels)
            unknown = [c for c in channels if c not in SENSOR_CHANNELS]
            if unknown:
                raise InputError(f"sensor model: dropout[{index}].channels: unknown channel '{unknown[0]}'")
            dropouts.append((start, end, channels))
        object.__setattr__(self, "dropouts", tuple(dropouts))

    def apply(self, columns: dict) -> dict:
        """A copy of ``columns`` (name -> array) with the faults applied to the sensor channels."""
        rng = np.random.default_rng(self.seed)
        t = np.asarray(columns["t"], dtype=float)
        faulty = dict(columns)
        for channel in SENSOR_CHANNELS:  # fixed order: the same seed gives the same noise per channel
            draw = rng.standard_normal(t.size)
            if channel not in columns:
                continue
            values = np.asarray(columns[channel], dtype=float)
            if self.delay.get(channel, 0.0) > 0:
                values = np.interp(t - self.delay[channel], t, values)  # held at its first value before t0 + delay
            values = values + self.bias.get(channel, 0.0) + self.noise.get(channel, 0.0) * draw
            step = self.quantization.get(channel, 0.0)
            if step > 0:
                values = np.round(values / step) * step
            for start, end, channels in self.dropouts:
                if channel in channels:
                    values = np.where((t >= start) & (t < end), np.nan, values)
            if channel in self.stuck:
                frozen_from = np.searchsorted(t, self.stuck[channel])
                if frozen_from < t.size:
                    values = values.copy()
                    values[frozen_from:] = values[frozen_from]
            if channel in self.dead:
                values = np.where(t >= self.dead[channel], 0.0, values)
            faulty[channel] = values
        return faulty


def esp(seed: int = DEFAULT_SEED) -> SensorModel:
    """The ESP-like default noise levels."""
    return SensorModel(noise=dict(ESP_NOISE), seed=seed, name="esp")


def load_sensors(spec: str | Path) -> SensorModel:
    """``"esp"`` or a sensor file (TOML: ``seed`` and a ``[noise]`` table)."""
    if str(spec) == "esp":
        return esp()
    path = Path(spec)
    data = read_toml(path, "sensor file")
    unknown = first_unknown(data, {"seed", "noise", "bias", "quantization", "delay", "dropout", "stuck", "dead"})
    if unknown is not None:
        raise InputError(f"{path}: unknown table or key '{unknown}'")
    dropouts = data.get("dropout", [])
    if not isinstance(dropouts, list) or not all(isinstance(item, dict) for item in dropouts):
        raise InputError(f"{path}: 'dropout' must be an array of tables ([[dropout]])")
    try:
        for index, item in enumerate(dropouts):
            extra = sorted(set(item) - {"start", "end", "channels"})
            if extra:
                raise InputError(f"sensor model: dropout[{index}]: unknown key '{extra[0]}'")
            if "start" not in item or "end" not in item:
                raise InputError(f"sensor model: dropout[{index}] needs start and end")
        return SensorModel(
            noise=data.get("noise", {}),
            seed=data.get("seed", DEFAULT_SEED),
            name=path.stem,
            bias=data.get("bias", {}),
            quantization=data.get("quantization", {}),
            delay=data.get("delay", {}),
            dropouts=tuple((item["start"], item["end"], item.get("channels")) for item in dropouts),
            stuck=data.get("stuck", {}),
            dead=data.get("dead", {}),
        )
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
