import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.errors import ParameterError
from vestim.physics.tyre import TyreCurve, magic_formula

peak_forms = st.tuples(
    st.floats(0.2, 1.5),  # mu
    st.floats(0.05, 0.97),  # mu_slide / mu
    st.floats(0.03, 0.4),  # slip_peak
)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(peak_forms)
def test_three_number_form_has_its_peak_where_asked(form):
    mu, ratio, slip_peak = form
    curve = TyreCurve.from_peak(mu, mu * ratio, slip_peak)
    # the value at slip_peak is mu, and it is the maximum: a dense scan finds nothing higher
    assert curve(slip_peak) == pytest.approx(mu, rel=1e-12)
    slips = np.linspace(0.0, 1.0, 20001)
    values = curve(slips)
    assert values.max() <= mu * (1 + 1e-12)
    assert abs(slips[np.argmax(values)] - slip_peak) <= 1e-4 + 1e-12
    # and the peak is a stationary point found independently by bisection
    assert curve.slip_at_peak == pytest.approx(slip_peak, rel=1e-9)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(peak_forms)
def test_three_number_form_tends_to_mu_slide(form):
    mu, ratio, slip_peak = form
    curve = TyreCurve.from_peak(mu, mu * ratio, slip_peak)
    assert curve.asymptote == pytest.approx(mu * ratio, rel=1e-12)
    # numerically: far out the curve approaches mu_slide, monotonically after the peak
    far = curve(np.array([1e3, 1e5, 1e7]))
    assert abs(far[-1] - mu * ratio) < 1e-4 * mu
    after = curve(np.linspace(slip_peak, 50.0, 5001))
    assert np.all(np.diff(after) <= 1e-12)


def test_curve_is_odd_and_passes_through_zero():
    curve = TyreCurve.from_peak(1.0, 0.8, 0.17)
    slips = np.linspace(-2, 2, 401)
    assert np.allclose(curve(slips), -curve(-slips), atol=1e-15)
    assert curve(0.0) == 0.0


def test_initial_slope_is_bcd():
    curve = TyreCurve(B=10.0, C=1.3, D=1.0, E=-0.5)
    h = 1e-7
    assert (curve(h) - curve(-h)) / (2 * h) == pytest.approx(curve.slope_at_zero, rel=1e-6)


def test_paper_equation_16_would_have_no_peak():
    # erratum 1: with C = (2/pi) asin(mu_s/mu) < 1 the curve is monotonic; ours peaks
    mu, mu_slide, slip_peak = 1.0, 0.8, 0.17
    paper_c = (2 / math.pi) * math.asin(mu_slide / mu)
    assert paper_c < 1
    ours = TyreCurve.from_peak(mu, mu_slide, slip_peak)
    assert 1 < ours.C < 2
    assert math.sin(ours.C * math.pi / 2) == pytest.approx(mu_slide / mu)


@pytest.mark.parametrize(
    "args, message",
    [
        ((1.0, 1.2, 0.17), "mu_slide"),
        ((1.0, 1.0, 0.17), "mu_slide"),
        ((1.0, 0.0, 0.17), "mu_slide"),
        ((-1.0, 0.5, 0.17), "mu must be > 0"),
        ((1.0, 0.8, 0.0), "slip_peak"),
        ((1.0, 0.8, 1.5), "slip_peak"),
        ((1.0, float("nan"), 0.17), "finite"),
    ],
)
def test_rejects_unphysical_three_number_forms(args, message):
    with pytest.raises(ParameterError, match=message):
        TyreCurve.from_peak(*args)


@pytest.mark.parametrize(
    "coefficients, message",
    [
        (dict(B=10, C=1.3, D=1.0, E=1.2), "E must be <= 1"),
        (dict(B=-1, C=1.3, D=1.0, E=0.0), "B must be > 0"),
        (dict(B=10, C=2.0, D=1.0, E=0.0), "C must be in"),
        (dict(B=10, C=1.3, D=0.0, E=0.0), "D must be > 0"),
        (dict(B=10, C=1.3, D=1.0, E=float("inf")), "finite"),
    ],
)
def test_rejects_unphysical_pacejka_coefficients(coefficients, message):
    with pytest.raises(ParameterError, match=message):
        TyreCurve(**coefficients)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.floats(-3, 3),
    st.floats(0.5, 30),
    st.floats(0.5, 1.95),
    st.floats(0.1, 1.5),
    st.floats(-20, 1),
)
def test_compiled_magic_formula_equals_py_func(slip, b, c, d, e):
    assert magic_formula(slip, b, c, d, e) == pytest.approx(magic_formula.py_func(slip, b, c, d, e), rel=1e-14, abs=1e-15)
    assert magic_formula(slip, b, c, d, e) == pytest.approx(float(TyreCurve(B=b, C=c, D=d, E=e)(slip)), rel=1e-12, abs=1e-14)
