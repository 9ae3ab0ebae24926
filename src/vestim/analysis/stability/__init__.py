"""The paper's section 3, computed: error bounds c1..c9, the matrix Q, its minors, k_r_min.

Method (see ``docs/stability.md``):

1. **Operating points.** Random points of an :class:`Envelope`: speed, steer, the slip
   angles of the front and rear axle (mapped to ``vy, r`` with the small-angle relations
   ``alpha_f = delta - (vy + r lf)/vx``, ``alpha_r = -(vy - r lr)/vx``), a slip ratio and a
   road friction per wheel (wheel speeds follow), and the CG accelerations the plant has
   there (so the loads are consistent).
2. **Constants (eqs 55-57).** With ``x~ = x - x_hat`` the force error is, by the mean-value
   theorem, ``F(x) - F(x - x~) = J x~`` with the Jacobian ``J = dF/d(vx, vy, r)`` of the
   observer's force model taken somewhere on the segment between ``x`` and ``x_hat``.  So
   the tightest constants are bounds of the Jacobian entries over the envelope widened by
   the error box: ``c1 = min(-dFx/dvx)``, ``c2 = max|dFx/dvy|``, ``c3 = max|dFx/dr|``,
   ``c4 = max|dFy/dvx|``, ``c5 = min(-dFy/dvy)``, ``c6 = max|dFy/dr|``,
   ``c7 = max|dMz/dvx|/Iz``, ``c8 = max|dMz/dvy|/Iz``, ``c9 = max(dMz/dr)/Iz`` (which may
   be negative: yaw damping).  Jacobians by central differences of the one model.
3. **Validation.** On independent random pairs ``(x, x~)`` the exact force errors are
   checked against eqs 55-57 with those constants; the fraction that holds is reported.
4. **Q (eq 59).** ``k_x = k_vx/(|dFx| + eta)``, ``k_y = k_vy/(|dFy| + eta)`` and
   ``k_rr = k_r/(|r~| + eta_yaw)`` (eqs 51-53) are evaluated at the largest error of the
   envelope: ``|dFx|, |dFy|`` the largest force errors seen on the validation pairs,
   ``|r~|`` the yaw-rate error bound.  Those are the smallest effective slopes; as the
   error shrinks they grow towards ``k / eta``, and the verdict is also checked along that
   way (``negative_definite_all_magnitudes``).
5. **Sylvester.** Q is negative definite iff its leading principal minors alternate,
   ``M1 < 0, M2 > 0, M3 < 0`` (the paper says "all negative", erratum 10).  ``M3`` is affine in
   ``Q33 = c9 - k_rr``, which gives the smallest ``k_r`` in closed form when ``M1 < 0 < M2``.

Parts: :mod:`.envelope` (the envelope and its file), :mod:`.operating_points` (truth states
and measurement rows), :mod:`.jacobian_bounds` (steps 2 and 3), :mod:`.sylvester` (steps 4
and 5, eq 62), :mod:`.region` (where c1 and c5 stay positive), :mod:`.lyapunov` (V along
simulated runs) and :mod:`.report` (the whole analysis and its report).
"""

from vestim.analysis.stability.envelope import Envelope, load_envelope
from vestim.analysis.stability.jacobian_bounds import (
    JACOBIAN_STEP_VELOCITY,
    JACOBIAN_STEP_YAW_RATE,
    ConstantsCheck,
    check_constants,
    error_constants,
    force_jacobians,
)
from vestim.analysis.stability.lyapunov import TRIAL_DURATION, TRIAL_LATERAL_FRACTION, TRIAL_TORQUE_FRACTION, V_FLOOR, simulate_lyapunov
from vestim.analysis.stability.operating_points import operating_points, sample_errors, sample_operating_points
from vestim.analysis.stability.region import REGION_POINTS, REGION_SLIP_ANGLE, REGION_SLIP_RATIO, REGION_SPEEDS, certified_region
from vestim.analysis.stability.report import MAGNITUDE_FRACTIONS, StabilityReport, analyse_stability, report_text
from vestim.analysis.stability.sylvester import is_negative_definite, k_y_interval, k_y_paper_bound, leading_minors, q_matrix, smallest_k_rr

__all__ = [
    "JACOBIAN_STEP_VELOCITY",
    "JACOBIAN_STEP_YAW_RATE",
    "MAGNITUDE_FRACTIONS",
    "REGION_POINTS",
    "REGION_SLIP_ANGLE",
    "REGION_SLIP_RATIO",
    "REGION_SPEEDS",
    "TRIAL_DURATION",
    "TRIAL_LATERAL_FRACTION",
    "TRIAL_TORQUE_FRACTION",
    "V_FLOOR",
    "ConstantsCheck",
    "Envelope",
    "StabilityReport",
    "analyse_stability",
    "certified_region",
    "check_constants",
    "error_constants",
    "force_jacobians",
    "is_negative_definite",
    "k_y_interval",
    "k_y_paper_bound",
    "leading_minors",
    "load_envelope",
    "operating_points",
    "q_matrix",
    "report_text",
    "sample_errors",
    "sample_operating_points",
    "simulate_lyapunov",
    "smallest_k_rr",
]
