"""Derive the constants of :mod:`vestim.physics.fastmath` (polynomial coefficients, reduction constants).

Run ``python tools/fit_fastmath.py`` and paste its output into ``src/vestim/fastmath.py``.

Method (our own, nothing is copied from a maths library):

- Each polynomial approximates what is left once the leading term is taken out:
  ``atan(z) = z + z t P(t)``, ``sin(r) = r + r u Q(u)`` and ``cos(w) = 1 + v K(v)`` with
  ``t = z^2``, ``u = r^2``, ``v = w^2``.  ``P``, ``Q`` and ``K`` are defined by their
  Maclaurin series, ``P(t) = sum_k (-1)^(k+1) t^k / (2k+3)``,
  ``Q(u) = sum_k (-1)^(k+1) u^k / (2k+3)!`` and ``K(v) = sum_k (-1)^(k+1) v^k / (2k+2)!``,
  summed in extended precision (``numpy.longdouble``, 64-bit significand on x86-64)
  far beyond its resolution.
- ``P``, ``Q`` and ``K`` are interpolated at the Chebyshev points of the first kind on their
  interval (the discrete cosine transform done in ``longdouble``), the Chebyshev series
  is converted to monomial form in ``longdouble``, and each coefficient is rounded to
  float64 once.  Chebyshev interpolation is within a small factor of the minimax
  polynomial of the same degree; the degree is chosen so that the approximation error
  (printed) stays far below the float64 rounding of the evaluation.
- Reduction constants (``atan`` of the interval centres, pi and pi/2) are computed with
  :mod:`decimal` at 50 digits (``atan`` by argument halving and its series, pi as
  ``4 atan(1)``) and split into a float64 head and a float64 tail.

The printed error columns evaluate the float64 coefficients in ``longdouble`` against
``numpy.arctan`` / ``numpy.sin`` in ``longdouble`` (approximation error only; the
float64 evaluation adds its own rounding, measured in ``tests/test_fastmath.py``).
"""

from __future__ import annotations

import math
import sys
from decimal import Decimal, getcontext

import numpy as np

EXTENDED = np.longdouble
#: Digits of the decimal arithmetic of the reduction constants.
DECIMAL_DIGITS = 50
#: The decimal atan halves its argument until it is below this, then sums the series.
DECIMAL_SERIES_REACH = Decimal("0.05")

#: atan: intervals of |x| centred on tan(k pi / 8), k = 0..3, plus the far interval
#: (atan(|x|) = pi/2 + atan(-1/|x|)); every reduced argument has |atan(z)| <= pi/16.
ATAN_INTERVALS = 4
ATAN_DEGREE = 7  # of P in t = z^2: atan(z) = z + z t P(t), |z| <= tan(pi/16), terms up to z^17
#: sin: |x| is reduced to |r| <= pi/4 (sin(r) with r = |x| or pi - |x|, or cos(w) with w = |x| - pi/2).
SIN_DEGREE = 6  # of Q in u = r^2: sin(r) = r + r u Q(u), terms up to r^15
COS_DEGREE = 6  # of K in v = w^2: cos(w) = 1 + v K(v), terms up to w^14
#: Each polynomial is fitted a little beyond its interval (relative margin), for the rounding of the reduction.
FIT_MARGIN = 1e-12
#: The first 50 decimals of pi, to check the decimal atan.
PI_DIGITS = "3.14159265358979323846264338327950288419716939937510"
#: Points of the printed error check.
CHECK_POINTS = 200_001
#: Series terms (far more than needed: t <= 0.04, u, v <= 0.62).
SERIES_TERMS = 60


def decimal_atan(x: Decimal) -> Decimal:
    """atan(x) to DECIMAL_DIGITS digits: atan(x) = 2 atan(x / (1 + sqrt(1 + x^2))), then the series."""
    doublings = 0
    while abs(x) > DECIMAL_SERIES_REACH:
        x = x / (1 + (1 + x * x).sqrt())
        doublings += 1
    total, power, square, k = Decimal(0), x, x * x, 0
    tolerance = Decimal(10) ** -(DECIMAL_DIGITS + 8)
    while abs(power) > tolerance:
        total += (-1) ** k * power / (2 * k + 1)
        power *= square
        k += 1
    return total * 2**doublings


getcontext().prec = DECIMAL_DIGITS + 10  # this script's decimal arithmetic, guard digits included
#: pi to DECIMAL_DIGITS digits (Decimal) and in extended precision.
PI_DECIMAL = 4 * decimal_atan(Decimal(1))
PI = EXTENDED(str(PI_DECIMAL))


def alternating_series(x, denominator):
    """``sum_k (-1)^(k+1) x^k / denominator(k)`` over SERIES_TERMS terms, in extended precision."""
    total = np.zeros_like(x)
    power = np.ones_like(x)
    for k in range(SERIES_TERMS):
        total += (-1) ** (k + 1) * power / EXTENDED(denominator(k))
        power = power * x
    return total


def atan_series_remainder(t):
    """P(t) = (atan(z)/z - 1)/t, z = sqrt(t): the Maclaurin series of atan, 1/(2k+3)."""
    return alternating_series(t, lambda k: 2 * k + 3)


def sin_series_remainder(u):
    """Q(u) = (sin(r)/r - 1)/u, r = sqrt(u): the Maclaurin series of sin, 1/(2k+3)!."""
    return alternating_series(u, lambda k: math.factorial(2 * k + 3))


def cos_series_remainder(v):
    """K(v) = (cos(w) - 1)/v, w = sqrt(v): the Maclaurin series of cos, 1/(2k+2)!."""
    return alternating_series(v, lambda k: math.factorial(2 * k + 2))


def chebyshev_interpolant(function, degree, lower, upper):
    """Monomial coefficients (extended, lowest first) of the Chebyshev interpolant on [lower, upper]."""
    count = degree + 1
    angles = PI * (np.arange(count, dtype=EXTENDED) + EXTENDED(0.5)) / count
    nodes = (lower + upper) / 2 + (upper - lower) / 2 * np.cos(angles)
    values = function(nodes)
    chebyshev = np.array([2 * np.sum(values * np.cos(j * angles)) / count for j in range(count)], dtype=EXTENDED)
    chebyshev[0] /= 2
    # T_j(s) with s = scale x + shift, built by the three-term recurrence as monomials in x
    scale = 2 / (upper - lower)
    shift = -(lower + upper) / (upper - lower)
    previous = np.zeros(count, dtype=EXTENDED)
    previous[0] = 1
    current = np.zeros(count, dtype=EXTENDED)
    current[0], current[1] = shift, scale
    monomial = chebyshev[0] * previous + chebyshev[1] * current
    for j in range(2, count):
        following = 2 * shift * current - previous
        following[1:] += 2 * scale * current[:-1]
        monomial += chebyshev[j] * following
        previous, current = current, following
    return monomial


def horner(coefficients, x):
    """Polynomial with lowest-first ``coefficients`` at ``x`` (extended precision)."""
    result = np.full_like(x, coefficients[-1])
    for coefficient in coefficients[-2::-1]:
        result = result * x + coefficient
    return result


def as_float64(coefficients):
    """The coefficients rounded to float64, held in extended precision for evaluation."""
    return np.array([float(value) for value in coefficients], dtype=EXTENDED)


def split(value: Decimal) -> tuple[float, float]:
    """Float64 head (value rounded) and tail (the rest, rounded) of a decimal value."""
    head = float(value)
    return head, float(value - Decimal(head))


def main() -> int:
    if np.finfo(EXTENDED).nmant < 63:
        print("numpy.longdouble has no 64-bit significand here; run on x86-64 Linux", file=sys.stderr)
        return 1
    if abs(PI_DECIMAL - Decimal(PI_DIGITS)) > Decimal("1e-48"):
        print("the decimal atan is wrong: 4 atan(1) is not pi", file=sys.stderr)
        return 1
    print("# --- generated by tools/fit_fastmath.py (Chebyshev interpolation in numpy.longdouble) ---")
    print(f"# atan: {ATAN_INTERVALS} intervals centred on tan(k pi/8) plus the far one; P of degree {ATAN_DEGREE}")
    breaks = [math.tan((2 * k - 1) * math.pi / 16) for k in range(1, ATAN_INTERVALS + 1)]
    for k, edge in enumerate(breaks, start=1):
        print(f"ATAN_EDGE_{k} = {edge!r}  # ~tan({2 * k - 1} pi/16)")
    for k in range(1, ATAN_INTERVALS):
        centre = float(np.tan(EXTENDED(k) * PI / 8))
        head, tail = split(decimal_atan(Decimal(centre)))
        print(f"ATAN_CENTRE_{k} = {centre!r}  # ~tan({k} pi/8)")
        print(f"ATAN_OF_CENTRE_{k}_HEAD = {head!r}")
        print(f"ATAN_OF_CENTRE_{k}_TAIL = {tail!r}")
    head, tail = split(PI_DECIMAL / 2)
    print(f"HALF_PI_HEAD = {head!r}")
    print(f"HALF_PI_TAIL = {tail!r}")
    atan_reach = EXTENDED(math.tan(math.pi / 16)) * EXTENDED(1.0 + FIT_MARGIN)
    atan_coefficients = chebyshev_interpolant(atan_series_remainder, ATAN_DEGREE, EXTENDED(0), atan_reach**2)
    for power, value in enumerate(atan_coefficients):
        print(f"ATAN_P{power} = {float(value)!r}")

    print(f"# sin: |r| <= pi/4 for sin(r) (Q of degree {SIN_DEGREE}) and cos(w) (K of degree {COS_DEGREE})")
    head, tail = split(PI_DECIMAL)
    print(f"PI_HEAD = {head!r}")
    print(f"PI_TAIL = {tail!r}")
    print(f"QUARTER_PI = {float(PI_DECIMAL / 4)!r}")
    print(f"THREE_QUARTER_PI = {float(3 * PI_DECIMAL / 4)!r}")
    quarter_pi = PI / 4 * EXTENDED(1.0 + FIT_MARGIN)
    sin_coefficients = chebyshev_interpolant(sin_series_remainder, SIN_DEGREE, EXTENDED(0), quarter_pi**2)
    for power, value in enumerate(sin_coefficients):
        print(f"SIN_Q{power} = {float(value)!r}")
    cos_coefficients = chebyshev_interpolant(cos_series_remainder, COS_DEGREE, EXTENDED(0), quarter_pi**2)
    for power, value in enumerate(cos_coefficients):
        print(f"COS_K{power} = {float(value)!r}")

    z = np.linspace(EXTENDED(0), atan_reach, CHECK_POINTS, dtype=EXTENDED)[1:]
    atan_error = np.max(np.abs((z + z**3 * horner(as_float64(atan_coefficients), z * z)) / np.arctan(z) - 1))
    w = np.linspace(EXTENDED(0), quarter_pi, CHECK_POINTS, dtype=EXTENDED)[1:]
    sin_error = np.max(np.abs((w + w**3 * horner(as_float64(sin_coefficients), w * w)) / np.sin(w) - 1))
    cos_error = np.max(np.abs((1 + w**2 * horner(as_float64(cos_coefficients), w * w)) / np.cos(w) - 1))
    print(f"# approximation error (float64 coefficients evaluated in extended precision), relative: atan {float(atan_error):.2e} "
          f"on |z| <= tan(pi/16), sin {float(sin_error):.2e} and cos {float(cos_error):.2e} on |w| <= pi/4")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
