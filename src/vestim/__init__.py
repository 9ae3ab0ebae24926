"""vestim: vehicle state estimation (vx, vy, yaw rate) from ESP sensors.

The public API::

    from vestim import load_vehicle, default_vehicle, run_scenario, SlidingModeObserver
"""

from vestim.constants import VERSION
from vestim.errors import InputError, ParameterError, VestimError
from vestim.physics.params import AxleTyres, ObserverGains, Vehicle, default_vehicle, load_vehicle
from vestim.physics.tyre import TyreCurve
from vestim.physics.uncertainty import UncertaintyModel

__version__ = VERSION

__all__ = [
    "AxleTyres",
    "InputError",
    "ObserverGains",
    "ParameterError",
    "TyreCurve",
    "UncertaintyModel",
    "Vehicle",
    "VestimError",
    "default_vehicle",
    "load_vehicle",
    "run_scenario",
    "SlidingModeObserver",
    "StateEstimate",
]


def __getattr__(name):
    # heavier modules are imported on first use so that `import vestim` stays quick
    if name == "run_scenario":
        from vestim.simulation.loop import run_scenario

        return run_scenario
    if name in ("SlidingModeObserver", "StateEstimate"):
        from vestim import estimators

        return getattr(estimators, name)
    raise AttributeError(f"module 'vestim' has no attribute {name!r}")
