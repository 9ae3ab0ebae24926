"""State estimators sharing one shape (see :mod:`vestim.estimators.base`), found by name in the registry.

Each estimator module registers itself (:mod:`vestim.estimators.registry`) when it is
imported; the imports below, in the order tables show the estimators, are the whole list.
``registered`` and ``unregister`` (a test's own estimator) are importable here but not public.
"""

# imported to register them, in registration order: the paper's observer first
from vestim.estimators import smo  # noqa: F401, I001
from vestim.estimators import ekf, ukf  # noqa: F401
from vestim.estimators import references, linear_kf  # noqa: F401
from vestim.estimators.base import EstimateResult, Sample, StateEstimate
from vestim.estimators.ekf import ExtendedKalmanFilter, run_ekf
from vestim.estimators.registry import Estimator, estimators, get, names, register, registered, unregister  # noqa: F401  (registered, unregister: a test's own estimator)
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
