"""What an estimator's exported C is made of, said in Python terms (:mod:`vestim.deploy` writes the C).

An estimator that exports registers an ``export`` hook (:attr:`vestim.estimators.registry.Estimator.export`):
``(vehicle, options) -> ExportPlan``.  The plan names the compiled kernel of one streaming step and
its arguments, each the real Python object the kernel takes, tagged with where the C keeps it:

- :class:`Parameter`: a value of the vehicle or the tuning (read-only in the step; the FMU's tunable parameters);
- :class:`State`: an array the step updates or uses as scratch (the estimate, the covariance, workspaces);
- :data:`PREVIOUS`, :data:`CURRENT`: the measurement rows of the previous sample used and of this one;
- :data:`STEP`: the time step [s];
- :class:`Group`: a tuple of these (a kernel that takes a tuple of arrays).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

#: The streaming patterns the C step follows: that of SlidingModeObserver.step (hold the sample, step with the
#: held one) and that of KalmanStreaming.step (predict from the previous sample used, update with this one).
STREAMING_PATTERNS = ("hold-then-step", "predict-update")


@dataclass(frozen=True)
class Parameter:
    name: str  # the C member, e.g. "vehicle"
    value: object  # an array, a number, or a tuple of them
    fields: tuple | None = None  # names of a plain tuple's items (a namedtuple has its own)


@dataclass(frozen=True)
class State:
    name: str
    value: object  # its initial value (an array or a namedtuple of arrays)


@dataclass(frozen=True)
class Input:
    name: str  # "previous", "current" or "dt"


@dataclass(frozen=True)
class Group:
    items: tuple


PREVIOUS = Input("previous")
CURRENT = Input("current")
STEP = Input("dt")


@dataclass(frozen=True)
class ExportPlan:
    """One estimator's streaming step, for export."""

    pattern: str  # one of STREAMING_PATTERNS
    kernel: Callable  # the compiled step: returns its flags (alone or beside arrays it updates in place)
    arguments: tuple  # Parameter, State, Input or Group values, one per kernel argument
    estimate: str = "x"  # the State holding (vx, vy, yaw rate)
    vehicle: str = "vehicle"  # the Parameter holding the vehicle's kernel array
    tyre: str = "tyre"  # the Parameter holding the tyre's kernel array
    covariance: str | None = None  # the State holding the estimate's covariance (a Kalman filter's P; None: none), for its standard deviations
    starts_as: tuple = ()  # (State name, Parameter name) pairs: the state starts as a copy of the parameter

    def __post_init__(self):
        if self.pattern not in STREAMING_PATTERNS:
            raise ValueError(f"export pattern must be one of {STREAMING_PATTERNS}, got {self.pattern!r}")
