"""Settings of the online sensor-offset estimate (the vehicle file's ``[offsets]`` table).

Four offsets, each a bounded random walk learnt from a relation of the measured signals that
holds whatever the tyres do, where that relation holds: see
:mod:`vestim.estimators.offsets` and docs/real-data.md for the relations and why these defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from vestim.checks import positive_fields
from vestim.errors import ParameterError

#: The offsets, in the order of every per-offset array: ax bias (and road grade), ay bias (and bank), yaw-rate bias, steering offset.
OFFSET_CHANNELS = ("ax", "ay", "yaw_rate", "steer")


@dataclass(frozen=True)
class OffsetTracking:
    """How the sensor offsets are estimated online (SI units; the vehicle file's ``[offsets]``)."""

    filter_time: float = 0.1  # s, tau of the first-order filters on the signals and their rates
    settle_time: float = 0.2  # s, how long the car must be steady (or still) before an offset learns
    min_speed: float = 5.0  # m/s, slowest speed at which the moving relations are used
    still_speed: float = 0.1  # m/s, fastest wheel speed x radius that counts as standing still
    still_acceleration: float = 0.2  # m/s^2, |dv/dt| of the wheel speeds below which a car that slow is at rest
    yaw_acceleration_gate: float = 0.02  # rad/s^2, |dr/dt| above which the car is not steady
    lateral_jerk_gate: float = 0.3  # m/s^3, |d ay/dt| above which the car is not steady
    longitudinal_jerk_gate: float = 0.5  # m/s^3, |d ax/dt| above which the car is not steady
    steer_rate_gate: float = 0.01  # rad/s, |d steer/dt| above which the car is not steady
    linear_range: float = 2.0  # m/s^2, |ay| below which the steady-state steer of the linear single-track model holds
    free_rolling: float = 0.5  # m/s^2, |ax| below which the wheels roll freely (no drive or brake slip)
    ax_bound: float = 2.0  # m/s^2, largest |ax bias| (a 20% grade)
    ay_bound: float = 2.0  # m/s^2, largest |ay bias| (a 12 deg bank)
    yaw_rate_bound: float = 0.05  # rad/s, largest |yaw-rate bias|
    steer_bound: float = 0.05  # rad, largest |steering offset| at the road wheels
    ax_drift: float = 0.01  # m/s^2/sqrt(s), random-walk rate of the ax bias
    ay_drift: float = 0.01  # m/s^2/sqrt(s), random-walk rate of the ay bias
    yaw_rate_drift: float = 0.001  # rad/s/sqrt(s), random-walk rate of the yaw-rate bias
    steer_drift: float = 0.001  # rad/sqrt(s), random-walk rate of the steering offset
    ax_noise: float = 0.22  # m/s^2 sqrt(s), what the ax relation's residual adds, per unit time
    ay_noise: float = 0.22  # m/s^2 sqrt(s)
    yaw_rate_noise: float = 0.05  # rad/s sqrt(s): the rear wheel-speed difference is noisy (0.1 rad/s of wheel-speed noise is 0.03 rad/s of yaw rate)
    steer_noise: float = 0.01  # rad sqrt(s)

    def __post_init__(self):
        positive_fields(self, "offsets")
        if self.still_speed >= self.min_speed:
            raise ParameterError(f"offsets.still_speed ({self.still_speed:g} m/s) must be below offsets.min_speed ({self.min_speed:g} m/s)")

    def replace(self, **changes) -> "OffsetTracking":
        """A copy with some settings changed (validated again)."""
        return replace(self, **changes)

    def per_offset(self, kind: str) -> tuple[float, float, float, float]:
        """``bound``, ``drift`` or ``noise`` of each offset, in :data:`OFFSET_CHANNELS` order."""
        return tuple(getattr(self, f"{channel}_{kind}") for channel in OFFSET_CHANNELS)


#: The defaults (chosen on `paper` with an ay bias and a steering offset, checked on `paper` and `paper --sensors esp`: docs/real-data.md).
DEFAULT_OFFSETS = OffsetTracking()
