"""Magic Formula tyre curves (paper eqs 13-18, corrected).

A curve maps a slip (longitudinal slip ratio, or lateral slip ``sin(alpha)``) to a
force per unit normal load::

    f(s) = D sin(C atan(B s - E (B s - atan(B s))))          (eq 15)

It is given either by Pacejka's coefficients ``B, C, D, E`` or by the paper's three
numbers: the peak friction ``mu`` reached at ``slip_peak`` and the sliding friction
``mu_slide`` approached as the slip grows without bound.  The paper's eq (16)
``C = (2/pi) asin(mu_slide/mu)`` gives ``C < 1``, a curve without a peak; the relation
that puts the peak ``mu`` at ``slip_peak`` and the asymptote at ``mu_slide`` is
``C = 2 - (2/pi) asin(mu_slide/mu)`` so that ``sin(C pi / 2) = mu_slide / mu``
(erratum 1 of ``docs/deviations.md``).  Eqs (17) and (18) are used as printed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from vestim.checks import is_number
from vestim.errors import ParameterError
from vestim.layout import layout_blocks
from vestim.physics import fastmath

#: The PAC2002 combined-slip weighting coefficients a ``[tyre.combined]`` table must give (:class:`vestim.physics.combined_slip.CombinedSlip`).
COMBINED_WEIGHTING_KEYS = ("r_bx1", "r_bx2", "r_cx1", "r_ex1", "r_by1", "r_by2", "r_cy1", "r_ey1")
#: Its optional coefficients of the lateral force the slip ratio induces (0: none).
COMBINED_INDUCED_KEYS = ("r_vy1", "r_vy4", "r_vy5", "r_vy6")

#: The kernels' flat tyre array, block by block ``(name, entries, unit)``: 4 entries (fl, fr, rl, rr) per
#: pure-slip coefficient, the longitudinal and lateral blocks of a coefficient side by side, so that the 8
#: entries from ``long_B`` are B of all eight curves (the lanes of fastmath.magic_formula_lanes); D is the
#: peak per unit nominal mu. Then the combined-slip flag (1.0: the forces are weighted for combined slip;
#: 0.0: pure slip, the paper's tyres) and its coefficients (:mod:`vestim.physics.combined_slip`).
TYRE_LAYOUT = (
    *((f"{direction}_{letter}", 4, "-") for letter in "BCDE" for direction in ("long", "lat")),
    ("combined_slip", 1, "-"),
    *((key, 1, "-") for key in COMBINED_WEIGHTING_KEYS + COMBINED_INDUCED_KEYS),
)
#: The first entry of each block of :data:`TYRE_LAYOUT`, by name.
TYRE_FIRST = {name: first for name, first, _, _ in layout_blocks(TYRE_LAYOUT)}
#: Entries of the tyre array.
TYRE_SIZE = sum(entries for _, entries, _ in TYRE_LAYOUT)

#: Largest curvature factor of a physical curve: beyond it the force changes sign.
CURVATURE_E_MAX = 1.0
#: Shape factor bounds: C >= 2 turns the asymptote negative.
SHAPE_C_MAX = 2.0
#: A curve's keys in a vehicle file: the paper's three numbers, or Pacejka's coefficients.
PEAK_KEYS = ("mu", "mu_slide", "slip_peak")
PACEJKA_KEYS = ("B", "C", "D", "E")


@njit(cache=True)
def magic_formula(slip, stiffness_b, shape_c, peak_d, curvature_e):
    """Force per unit normal load of one Magic Formula curve (eq 15), with libm's atan and sin.

    The reference the tests hold the kernels to: the model and :class:`TyreCurve` use
    :func:`vestim.physics.fastmath.magic_formula`, the same curve without library calls (so that
    the model's loop over the wheels runs in SIMD registers), within 1e-14 of this one.

    Parameters
    ----------
    slip : float
        Slip ratio [-] (longitudinal) or ``sin(alpha)`` [-] (lateral).
    stiffness_b, shape_c, peak_d, curvature_e : float
        Pacejka's B, C, D, E.

    Returns
    -------
    float
        Friction force divided by normal load [-].
    """
    bs = stiffness_b * slip
    return peak_d * math.sin(shape_c * math.atan(bs - curvature_e * (bs - math.atan(bs))))


@njit(cache=True)
def magic_formula_array(slips, stiffness_b, shape_c, peak_d, curvature_e, out):
    """The model's eq 15 (:func:`vestim.physics.fastmath.magic_formula`) at every slip of ``slips`` into ``out`` (same shape, 1-D)."""
    for index in range(slips.shape[0]):
        out[index] = fastmath.magic_formula(slips[index], stiffness_b, shape_c, peak_d, curvature_e)


@dataclass(frozen=True)
class TyreCurve:
    """One Magic Formula curve, force per unit load against slip.

    Construct with Pacejka's coefficients, or with :meth:`from_peak` from the
    paper's three numbers.  The constructor validates; an invalid curve raises
    :class:`~vestim.errors.ParameterError`.
    """

    B: float  # stiffness factor [-]                     (paper: B, eq 17)
    C: float  # shape factor [-], 0 < C < 2               (paper: C, eq 16 corrected)
    D: float  # peak value [-], the peak friction coefficient (paper: mu)
    E: float  # curvature factor [-], E <= 1               (paper: E, eq 18)

    def __post_init__(self):
        for name in ("B", "C", "D", "E"):
            value = getattr(self, name)
            if not is_number(value):
                raise ParameterError(f"tyre coefficient {name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.B <= 0.0:
            raise ParameterError(f"tyre coefficient B must be > 0, got {self.B}")
        if not 0.0 < self.C < SHAPE_C_MAX:
            raise ParameterError(f"tyre coefficient C must be in (0, 2), got {self.C} (C >= 2 reverses the force)")
        if self.D <= 0.0:
            raise ParameterError(f"tyre coefficient D must be > 0, got {self.D}")
        if self.E > CURVATURE_E_MAX:
            raise ParameterError(f"tyre coefficient E must be <= 1, got {self.E} (E > 1 reverses the force at large slip)")

    @classmethod
    def from_peak(cls, mu: float, mu_slide: float, slip_peak: float) -> "TyreCurve":
        """Curve with peak ``mu`` at ``slip_peak`` and asymptote ``mu_slide`` (eqs 16-18 corrected).

        Parameters
        ----------
        mu : float
            Peak friction coefficient [-] (paper: mu).
        mu_slide : float
            Sliding friction coefficient [-], the limit at large slip, ``0 < mu_slide < mu``
            (paper: mu_s).
        slip_peak : float
            Slip at which the peak is reached [-], ``0 < slip_peak <= 1`` (paper: lambda_m).
        """
        for name, value in (("mu", mu), ("mu_slide", mu_slide), ("slip_peak", slip_peak)):
            if not is_number(value):
                raise ParameterError(f"tyre {name} must be a finite number, got {value!r}")
        if mu <= 0.0:
            raise ParameterError(f"tyre mu must be > 0, got {mu}")
        if not 0.0 < mu_slide < mu:
            raise ParameterError(f"tyre mu_slide must satisfy 0 < mu_slide < mu, got mu_slide={mu_slide}, mu={mu}")
        if not 0.0 < slip_peak <= 1.0:
            raise ParameterError(f"tyre slip_peak must be in (0, 1], got {slip_peak}")
        shape_c = 2.0 - (2.0 / math.pi) * math.asin(mu_slide / mu)  # eq 16, corrected
        stiffness_b = mu / (slip_peak * shape_c)  # eq 17
        b_peak = stiffness_b * slip_peak
        curvature_e = (b_peak - math.tan(math.pi / (2.0 * shape_c))) / (b_peak - math.atan(b_peak))  # eq 18
        return cls(B=stiffness_b, C=shape_c, D=mu, E=curvature_e)

    def __call__(self, slip):
        """Force per unit load at ``slip`` (float or array)."""
        import numpy as np

        slips = np.asarray(slip, dtype=float)
        flat = np.ascontiguousarray(slips.reshape(-1))
        out = np.empty_like(flat)
        magic_formula_array(flat, self.B, self.C, self.D, self.E, out)  # the model's eq 15
        return out.reshape(slips.shape) if slips.ndim else float(out[0])

    @property
    def slope_at_zero(self) -> float:
        """Initial slope ``B C D`` [-] (force per unit load per unit slip)."""
        return self.B * self.C * self.D

    @property
    def asymptote(self) -> float:
        """Limit of the force per unit load as the slip grows without bound [-]."""
        return self.D * math.sin(self.C * math.pi / 2.0)

    @property
    def slip_at_peak(self) -> float:
        """Slip where the curve peaks [-]; ``inf`` if it has no peak (``C <= 1``)."""
        if self.C <= 1.0:
            return math.inf
        target = math.tan(math.pi / (2.0 * self.C))
        # the inner argument B s - E (B s - atan(B s)) is increasing for E <= 1: bisect on x = B s
        low, high = 0.0, 1.0
        while high - self.E * (high - math.atan(high)) < target:
            high *= 2.0
        for _ in range(200):
            mid = 0.5 * (low + high)
            if mid - self.E * (mid - math.atan(mid)) < target:
                low = mid
            else:
                high = mid
        return 0.5 * (low + high) / self.B

    def scaled(self, factor: float) -> "TyreCurve":
        """The same curve with its peak ``D`` multiplied by ``factor`` (a friction change)."""
        return TyreCurve(B=self.B, C=self.C, D=self.D * factor, E=self.E)


def curve_from_table(table: dict, source: str, name: str) -> TyreCurve | None:
    """The curve a vehicle file's tyre table ``[name]`` of ``source`` gives, or None if it gives none (only subtables).

    Either the paper's ``mu, mu_slide, slip_peak`` or Pacejka's ``B, C, D, E``; anything else is a
    one-line :class:`~vestim.errors.ParameterError` naming ``source`` and the key.
    """
    curve_keys = {k for k in table if not isinstance(table[k], dict)}
    if not curve_keys:
        return None
    unknown = sorted(curve_keys - set(PEAK_KEYS) - set(PACEJKA_KEYS))
    if unknown:
        raise ParameterError(f"{source}: unknown key '{name}.{unknown[0]}'")
    has_peak = curve_keys & set(PEAK_KEYS)
    has_pacejka = curve_keys & set(PACEJKA_KEYS)
    if has_peak and has_pacejka:
        raise ParameterError(
            f"{source}: [{name}] gives either mu, mu_slide, slip_peak or B, C, D, E, not both "
            f"(found {', '.join(sorted(curve_keys))})"
        )
    keys = PEAK_KEYS if has_peak else PACEJKA_KEYS
    missing = [k for k in keys if k not in table]
    if missing:
        raise ParameterError(f"{source}: missing key '{name}.{missing[0]}'")
    values = {}
    for key in keys:
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{source}: key '{name}.{key}' must be a number, got {value!r}")
        values[key] = float(value)
    try:
        if has_peak:
            return TyreCurve.from_peak(values["mu"], values["mu_slide"], values["slip_peak"])
        return TyreCurve(**values)
    except ParameterError as error:
        raise ParameterError(f"{source}: [{name}] {error}") from None
