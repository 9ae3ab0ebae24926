"""State estimators sharing one shape (see :mod:`vestim.estimators.base`).

``ESTIMATORS`` maps the names accepted by ``--observer`` to their batch functions, all
called as ``run(vehicle, times, measurements, initial=...)``.
"""

from vestim.estimators.base import EstimateResult, Sample, StateEstimate
from vestim.estimators.ekf import ExtendedKalmanFilter, run_ekf
from vestim.estimators.smo import SlidingModeObserver, run_smo
from vestim.estimators.ukf import UnscentedKalmanFilter, run_ukf

#: The model-based estimators, by the name ``--observer`` takes.
ESTIMATORS = {"smo": run_smo, "ekf": run_ekf, "ukf": run_ukf}

__all__ = [
    "ESTIMATORS",
    "EstimateResult",
    "ExtendedKalmanFilter",
    "Sample",
    "SlidingModeObserver",
    "StateEstimate",
    "UnscentedKalmanFilter",
    "run_ekf",
    "run_smo",
    "run_ukf",
]
