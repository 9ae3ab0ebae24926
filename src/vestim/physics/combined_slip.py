"""Combined slip: how each tyre force falls while the tyre also slips the other way.

The Magic Formula's combined-slip weighting in its PAC2002 form, optional per vehicle (the
vehicle file's ``[tyre.combined]``; without it vestim's forces are the paper's, pure slip):
:class:`CombinedSlip` holds the coefficients, :func:`combined_slip_entries` puts them in the
kernels' tyre array (a block after the pure-slip curves of :mod:`vestim.physics.model`), and
:func:`combined_slip_forces` weights one wheel's pure-slip forces, inside
:func:`vestim.physics.model.unit_forces`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from vestim.checks import is_number
from vestim.errors import ParameterError
from vestim.physics import fastmath
from vestim.physics.tyre import COMBINED_INDUCED_KEYS, COMBINED_WEIGHTING_KEYS, CURVATURE_E_MAX, TYRE_FIRST, TYRE_SIZE

# --- the combined-slip block of the tyre array (vestim.physics.tyre.TYRE_LAYOUT), after the eight pure-slip curves ---
COMBINED_SLIP = TYRE_FIRST["combined_slip"]  # 1.0: the forces are weighted for combined slip; 0.0: pure slip (the paper's tyres)
COMBINED_LONG_B1, COMBINED_LONG_B2, COMBINED_LONG_C, COMBINED_LONG_E = (TYRE_FIRST[key] for key in COMBINED_WEIGHTING_KEYS[:4])  # r_bx1 .. r_ex1
COMBINED_LAT_B1, COMBINED_LAT_B2, COMBINED_LAT_C, COMBINED_LAT_E = (TYRE_FIRST[key] for key in COMBINED_WEIGHTING_KEYS[4:])  # r_by1 .. r_ey1
INDUCED_PEAK, INDUCED_ANGLE, INDUCED_SHAPE, INDUCED_STIFFNESS = (TYRE_FIRST[key] for key in COMBINED_INDUCED_KEYS)
COMBINED_END = TYRE_SIZE  # the block is the array's last


#: Largest shape factor of a combined-slip weighting, and largest |r_vy5|: the domain of
#: :func:`vestim.physics.fastmath.cos` and ``sin`` (5 pi / 4) over the range of atan (pi / 2).
COMBINED_SHAPE_MAX = 2.5


@dataclass(frozen=True)
class CombinedSlip:
    """How each tyre force falls while the tyre also slips the other way (combined slip).

    The Magic Formula's combined-slip weighting in its PAC2002 form (Pacejka, *Tyre and Vehicle
    Dynamics*, 2nd ed., section 4.3.2), with the coefficients' PAC2002 names, at zero camber and
    without the small horizontal shifts (``r_hx1``, ``r_hy1``, ``r_by3``), and with vestim's
    lateral slip ``sin(alpha)`` for ``alpha``, as the pure-slip curves take it.  With ``kappa``
    the slip ratio (> 0 driving) and ``s = sin(alpha)`` (ISO 8855)::

        F_x = G_x F_x0,  G_x = cos(r_cx1 atan(B_x s - r_ex1 (B_x s - atan(B_x s)))),  B_x = r_bx1 cos(atan(r_bx2 kappa))
        F_y = G_y F_y0 + S_vy,  G_y = the same in kappa with r_by1, r_by2 (against s), r_cy1, r_ey1
        S_vy = mu_y F_z r_vy1 cos(atan(r_vy4 s)) sin(r_vy5 atan(r_vy6 kappa))

    ``mu_y F_z`` is the lateral curve's peak at the wheel's friction (so every force stays
    linear in the road friction).  ``S_vy``, the lateral force the slip ratio induces, points
    the same way on all four wheels, as the PAC2002 data give it (a car whose right tyres are
    mounted mirrored has it mirrored there: vestim does not).  One set for all four tyres.
    Without it (``Vehicle.combined_slip = None``) the forces are the paper's, pure slip.
    """

    r_bx1: float  # -, stiffness of G_x against sin(alpha) at zero slip ratio (PAC2002 RBX1)
    r_bx2: float  # -, how that stiffness falls with the slip ratio (RBX2)
    r_cx1: float  # -, shape factor of G_x, 0 < C <= 2.5 (RCX1)
    r_ex1: float  # -, curvature factor of G_x, <= 1 (REX1)
    r_by1: float  # -, stiffness of G_y against the slip ratio at zero slip angle (RBY1)
    r_by2: float  # -, how that stiffness falls with sin(alpha) (RBY2)
    r_cy1: float  # -, shape factor of G_y, 0 < C <= 2.5 (RCY1)
    r_ey1: float  # -, curvature factor of G_y, <= 1 (REY1)
    r_vy1: float = 0.0  # -, peak of the slip-induced lateral force per unit of mu_y F_z (RVY1; 0: none)
    r_vy4: float = 0.0  # -, how it falls with sin(alpha) (RVY4)
    r_vy5: float = 0.0  # -, its shape factor, |r_vy5| <= 2.5 (RVY5)
    r_vy6: float = 0.0  # -, its stiffness against the slip ratio (RVY6)

    def __post_init__(self):
        for name in COMBINED_WEIGHTING_KEYS + COMBINED_INDUCED_KEYS:
            value = getattr(self, name)
            if not is_number(value):
                raise ParameterError(f"tyre.combined.{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("r_bx1", "r_by1"):
            if getattr(self, name) < 0.0:
                raise ParameterError(f"tyre.combined.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("r_cx1", "r_cy1"):
            if not 0.0 < getattr(self, name) <= COMBINED_SHAPE_MAX:
                raise ParameterError(f"tyre.combined.{name} must be in (0, {COMBINED_SHAPE_MAX:g}], got {getattr(self, name)}")
        for name in ("r_ex1", "r_ey1"):
            if getattr(self, name) > CURVATURE_E_MAX:
                raise ParameterError(f"tyre.combined.{name} must be <= 1, got {getattr(self, name)}")
        if abs(self.r_vy5) > COMBINED_SHAPE_MAX:
            raise ParameterError(f"tyre.combined.r_vy5 must be within +-{COMBINED_SHAPE_MAX:g}, got {self.r_vy5}")


def combined_slip_from_table(values: dict) -> CombinedSlip:
    """The ``[tyre.combined]`` table's :class:`CombinedSlip`: its weighting keys all given, the induced force's optional."""
    missing = [key for key in COMBINED_WEIGHTING_KEYS if key not in values]
    if missing:
        raise ParameterError(f"missing key 'tyre.combined.{missing[0]}' (the weighting needs {', '.join(COMBINED_WEIGHTING_KEYS)})")
    return CombinedSlip(**values)


def combined_slip_entries(combined: CombinedSlip | None) -> tuple[float, ...]:
    """The block from :data:`COMBINED_SLIP` of the tyre array: the flag and the twelve coefficients (zeros without combined slip)."""
    if combined is None:
        return (0.0,) * (COMBINED_END - COMBINED_SLIP)
    return (1.0,) + tuple(getattr(combined, key) for key in COMBINED_WEIGHTING_KEYS + COMBINED_INDUCED_KEYS)


@njit(cache=True, error_model="numpy", forceinline=True)
def combined_slip_weight(slip, stiffness_b, shape_c, curvature_e):
    """``cos(C atan(B s - E (B s - atan(B s))))``: the weighting of one force by the other slip ``s``."""
    return fastmath.cos(fastmath.magic_formula_angle(slip, stiffness_b, shape_c, curvature_e))


@njit(cache=True, error_model="numpy", forceinline=True)
def combined_slip_forces(tyre, slip_ratio, lateral_slip, lateral_peak, traction, side):
    """The pure-slip forces per load ``traction, side`` of one wheel weighted for combined slip (:class:`CombinedSlip`).

    ``tyre`` is a vehicle's tyre array (its block from :data:`COMBINED_SLIP`), ``lateral_peak``
    the wheel's ``mu_y`` (its lateral curve's peak at its friction).  Returns ``(G_x F_t0, G_y
    F_s0 + S_vy) / F_z``; ``cos(atan(x))`` is taken as ``1 / sqrt(1 + x^2)``.
    """
    long_falls = tyre[COMBINED_LONG_B2] * slip_ratio
    lat_falls = tyre[COMBINED_LAT_B2] * lateral_slip
    induced_falls = tyre[INDUCED_ANGLE] * lateral_slip
    long_b = tyre[COMBINED_LONG_B1] / math.sqrt(1.0 + long_falls * long_falls)  # B_x,alpha = r_bx1 cos(atan(r_bx2 kappa))
    lat_b = tyre[COMBINED_LAT_B1] / math.sqrt(1.0 + lat_falls * lat_falls)  # B_y,kappa = r_by1 cos(atan(r_by2 s))
    induced = (
        lateral_peak * tyre[INDUCED_PEAK] / math.sqrt(1.0 + induced_falls * induced_falls)
        * fastmath.sin(tyre[INDUCED_SHAPE] * fastmath.atan(tyre[INDUCED_STIFFNESS] * slip_ratio))
    )  # fmt: skip  S_vy = mu_y r_vy1 cos(atan(r_vy4 s)) sin(r_vy5 atan(r_vy6 kappa))
    return (
        traction * combined_slip_weight(lateral_slip, long_b, tyre[COMBINED_LONG_C], tyre[COMBINED_LONG_E]),
        side * combined_slip_weight(slip_ratio, lat_b, tyre[COMBINED_LAT_C], tyre[COMBINED_LAT_E]) + induced,
    )
