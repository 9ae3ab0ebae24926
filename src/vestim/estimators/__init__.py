"""State estimators sharing one shape (see :mod:`vestim.estimators.base`)."""

from vestim.estimators.base import EstimateResult, Sample, StateEstimate
from vestim.estimators.smo import SlidingModeObserver, run_smo

__all__ = ["EstimateResult", "Sample", "SlidingModeObserver", "StateEstimate", "run_smo"]
