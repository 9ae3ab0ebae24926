"""How well the vehicle file knows its car: the ``[uncertainty]`` table, the error model behind every ``*_std`` column.

An estimate's error on a real car comes mostly from the vehicle file, not from the sensors'
noise: a cornering stiffness, a CG position or a rolling radius that is a few percent off
moves vy and vx by a bias the estimator cannot see.  This table says how far off the file
may be (one sigma), and how the calibration (``vestim calibrate-uncertainty``) scaled the
intervals on a drive with a reference.  The error model that turns it into a standard
deviation per sample is :mod:`vestim.estimators.uncertainty`; docs/uncertainty.md says how the
defaults were chosen.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from vestim.checks import positive_fields

#: The states an interval is given for, in the order of every per-state array (the ``*_std`` columns, the scales).
UNCERTAINTY_STATES = ("vx", "vy", "yaw_rate")


@dataclass(frozen=True)
class UncertaintyModel:
    """One-sigma uncertainty of the vehicle file and the calibrated scales (SI units; the vehicle file's ``[uncertainty]``)."""

    stiffness: float = 0.15  # -, relative uncertainty of the tyres' stiffness and of the mass, as they set the slip a force needs
    cg: float = 0.05  # m, uncertainty of the CG's position along the wheelbase (l_f, l_r)
    wheel_radius: float = 0.01  # -, relative uncertainty of the rolling radius (R_w): tyre wear, pressure, load
    vx_floor: float = 0.02  # m/s, what remains of vx's error with every parameter right (noise, integration)
    vy_floor: float = 0.01  # m/s, the same for vy
    yaw_rate_floor: float = 0.005  # rad/s, the same for the yaw rate: a gyro's bias left after its offset is removed
    scale_vx: float = 1.0  # -, calibrated factor on vx_std (vestim calibrate-uncertainty)
    scale_vy: float = 1.0  # -, calibrated factor on vy_std
    scale_yaw_rate: float = 1.0  # -, calibrated factor on yaw_rate_std

    def __post_init__(self):
        positive_fields(self, "uncertainty")

    def replace(self, **changes) -> "UncertaintyModel":
        """A copy with some entries changed (validated again)."""
        return replace(self, **changes)

    def scales(self) -> tuple[float, float, float]:
        """The calibrated factors of :data:`UNCERTAINTY_STATES`."""
        return tuple(getattr(self, f"scale_{state}") for state in UNCERTAINTY_STATES)

    def to_table(self) -> dict:
        """The ``[uncertainty]`` table that reads back to this model."""
        return {item.name: getattr(self, item.name) for item in fields(self)}

    def kernel_array(self) -> np.ndarray:
        """The entries in field order, the layout of :mod:`vestim.estimators.uncertainty`'s kernel."""
        return np.array([getattr(self, item.name) for item in fields(self)], dtype=float)


#: The keys of the ``[uncertainty]`` table.
UNCERTAINTY_KEYS = tuple(item.name for item in fields(UncertaintyModel))
#: The unit of each key.
UNCERTAINTY_UNITS = {"stiffness": "-", "cg": "m", "wheel_radius": "-", "vx_floor": "m/s", "vy_floor": "m/s", "yaw_rate_floor": "rad/s", "scale_vx": "-",
                     "scale_vy": "-", "scale_yaw_rate": "-"}  # fmt: skip
#: The defaults: chosen on the tune half of the generalization family (docs/uncertainty.md).
DEFAULT_UNCERTAINTY = UncertaintyModel()
