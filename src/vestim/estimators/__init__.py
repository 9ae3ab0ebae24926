"""State estimators sharing one shape (see :mod:`vestim.estimators.base`), found by name in the registry.

Each estimator module registers itself (:mod:`vestim.estimators.registry`) when it is
imported; the imports below, in the order tables show the estimators, are the whole list.
``registered`` and ``unregister`` (a test's own estimator) are importable here but not public.
"""

from vestim.estimators import smo  # noqa: I001  (registration order: the paper's observer first)
from vestim.estimators import ekf, ukf
from vestim.estimators import references, linear_kf
from vestim.estimators.base import EstimateResult, Sample, StateEstimate
from vestim.estimators.ekf import ExtendedKalmanFilter, run_ekf
from vestim.estimators.registry import Estimator, estimators, get, names, register, registered, unregister
from vestim.estimators.smo import SlidingModeObserver, run_smo
from vestim.estimators.ukf import UnscentedKalmanFilter, run_ukf

__all__ = [
    "Estimator",
    "EstimateResult",
    "ExtendedKalmanFilter",
    "Sample",
    "SlidingModeObserver",
    "StateEstimate",
    "UnscentedKalmanFilter",
    "estimators",
    "get",
    "names",
    "register",
    "run_ekf",
    "run_smo",
    "run_ukf",
]
