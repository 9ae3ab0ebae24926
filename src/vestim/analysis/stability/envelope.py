"""The operating envelope of a stability analysis and the envelope file that describes one."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from vestim.checks import first_unknown, is_number, read_toml
from vestim.errors import InputError
from vestim.physics.model import LOW_SPEED


#: Fewest and most operating points of an envelope's sampling (the most: about 15 s and 300 MB of `vestim stability`; memory grows with them).
MIN_POINTS, MAX_POINTS = 10, 10**5


@dataclass(frozen=True)
class Envelope:
    """Operating envelope and largest estimation error of a stability analysis (SI units)."""

    speed: tuple[float, float] = (10.0, 40.0)  # m/s, vx
    slip_ratio: tuple[float, float] = (-0.1, 0.1)  # -, each wheel
    slip_angle: tuple[float, float] = (-0.08, 0.08)  # rad, front and rear axle
    steer: tuple[float, float] = (-0.05, 0.05)  # rad, front road-wheel angle
    mu: tuple[float, float] = (0.5, 1.0)  # -, each wheel
    error_vx: float = 0.5  # m/s, largest |vx - vx_hat|
    error_vy: float = 0.3  # m/s, largest |vy - vy_hat|
    error_yaw_rate: float = 0.1  # rad/s, largest |r - r_hat|
    points: int = 4000  # operating points sampled for the constants
    seed: int = 1  # seed of every random draw

    def __post_init__(self):
        def check_range(name, low_limit=-math.inf, high_limit=math.inf):
            value = getattr(self, name)
            try:
                low, high = (float(v) for v in value)
            except (TypeError, ValueError):
                raise InputError(f"envelope.{name} must be two numbers [low, high], got {value!r}") from None
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise InputError(f"envelope.{name} must be [low, high] with low <= high, got {value!r}")
            if low < low_limit or high > high_limit:
                raise InputError(f"envelope.{name} must lie within [{low_limit:g}, {high_limit:g}], got {value!r}")
            object.__setattr__(self, name, (low, high))

        check_range("speed", 2.0 * LOW_SPEED, 100.0)
        check_range("slip_ratio", -0.9, 2.0)
        check_range("slip_angle", -1.0, 1.0)
        check_range("steer", -0.7, 0.7)
        check_range("mu", 0.05, 2.0)
        for name in ("error_vx", "error_vy", "error_yaw_rate"):
            value = getattr(self, name)
            if not is_number(value) or value <= 0:
                raise InputError(f"error.{name.removeprefix('error_')} must be a positive number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.error_vx >= self.speed[0] - LOW_SPEED:
            raise InputError(f"error.vx = {self.error_vx} m/s must be below the lowest speed {self.speed[0]} m/s")
        for name, (low, high) in (("points", (MIN_POINTS, MAX_POINTS)), ("seed", (0, None))):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
                bounds = f">= {low}" if high is None else f"from {low} to {high:.0e}"
                raise InputError(f"sampling.{name} must be an integer {bounds}, got {value!r}")


#: The keys each table of an envelope file may hold (all optional).
_ENVELOPE_KEYS = {"speed", "slip_ratio", "slip_angle", "steer", "mu"}
_ERROR_KEYS = {"vx", "vy", "yaw_rate"}
_SAMPLING_KEYS = {"points", "seed"}


def load_envelope(path: str | Path) -> Envelope:
    """Read an envelope file (TOML, tables ``[envelope]``, ``[error]``, ``[sampling]``, all optional)."""
    path = Path(path)
    data = read_toml(path, "envelope file")
    values = {}
    for table, keys, prefix in (("envelope", _ENVELOPE_KEYS, ""), ("error", _ERROR_KEYS, "error_"), ("sampling", _SAMPLING_KEYS, "")):
        content = data.pop(table, {})
        if not isinstance(content, dict):
            raise InputError(f"{path}: '{table}' must be a table")
        unknown = first_unknown(content, keys)
        if unknown is not None:
            raise InputError(f"{path}: unknown key '{table}.{unknown}'")
        values.update({prefix + key: value for key, value in content.items()})
    if data:
        raise InputError(f"{path}: unknown table or key '{sorted(data)[0]}'")
    try:
        return Envelope(**values)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
