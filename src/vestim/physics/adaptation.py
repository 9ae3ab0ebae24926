"""Settings of the online road-friction estimate (the vehicle file's ``[friction]`` table).

Every model-based estimator can adapt one friction scale on the friction it is told (a
log's ``mu_*`` columns, a scenario's, or the vehicle's nominal): see
:mod:`vestim.estimators.friction` and ``docs/friction.md`` for the law and why these defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from vestim.checks import positive_fields
from vestim.errors import ParameterError

#: Widest friction bounds a user may set: no road is below 0.05 or above 2 (racing slicks are ~1.7).
FRICTION_BOUND_RANGE = (0.05, 2.0)


@dataclass(frozen=True)
class FrictionAdaptation:
    """How the road friction is estimated online (SI units; the vehicle file's ``[friction]``).

    The estimate is one friction scale ``theta`` on the friction the estimator is told,
    fitted by recursive least squares with forgetting to the filtered yaw-moment balance
    ``I_z dr/dt = theta M_z(x_hat)`` (docs/friction.md, eqs F1-F6), and projected so that the
    highest wheel friction stays within ``[lower, upper]``.
    """

    lower: float = 0.1  # -, lowest road friction the estimate may take (projection bound)
    upper: float = 1.3  # -, highest road friction the estimate may take (projection bound)
    filter_time: float = 0.05  # s, tau of the first-order filter on both sides of the yaw-moment balance (F2)
    moment_scale: float = 200.0  # N m, sigma: the yaw-moment error counted as one unit (F4)
    forgetting_time: float = 0.3  # s, lambda: the memory of the least squares (F5)
    gain_limit: float = 3.0  # 1/s, largest least-squares gain P (F5)
    excitation: float = 300.0  # N m, |filtered yaw moment| below which friction is not observable: frozen
    force_gate: float = 800.0  # N, |m a - F_hat| above which the estimate has not converged: frozen
    yaw_gate: float = 0.02  # rad/s, |r - r_hat| above which the estimate has not converged: frozen
    settle_time: float = 0.05  # s, how long both gates must hold before adapting
    rate_limit: float = 2.0  # 1/s, fastest change of the road friction estimate (F6)
    braking_gate: float = 1.0  # m/s^2, deceleration -a_x above which the friction is frozen: brake balance, combined slip, load transfer
    driving_gate: float = 1.0  # m/s^2, acceleration a_x above which the friction is frozen, tyres without combined slip
    combined_driving_gate: float = 2.0  # m/s^2, the same for tyres with combined slip (Vehicle.combined_slip)

    def __post_init__(self):
        positive_fields(self, "friction")
        low, high = FRICTION_BOUND_RANGE
        if not low <= self.lower < self.upper <= high:
            raise ParameterError(
                f"friction bounds must satisfy {low:g} <= friction.lower < friction.upper <= {high:g}, got [{self.lower:g}, {self.upper:g}]"
            )

    def driving_gate_for(self, combined_slip: bool) -> float:
        """The acceleration [m/s^2] above which the friction is frozen, for tyres with combined slip or without."""
        return self.combined_driving_gate if combined_slip else self.driving_gate

    def replace(self, **changes) -> "FrictionAdaptation":
        """A copy with some settings changed (validated again)."""
        return replace(self, **changes)


#: The defaults (tuned on `paper-mu`, checked on `mu-step`, `wet` and a straight drive: docs/friction.md).
DEFAULT_FRICTION = FrictionAdaptation()
