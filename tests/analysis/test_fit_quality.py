"""The standard errors of a least-squares fit, against the textbook straight line."""

import numpy as np
import pytest

from vestim.analysis.fit_quality import standard_errors


def test_a_straight_line_has_the_textbook_standard_errors():
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 10.0, 200)
    y = 2.0 * x + 5.0 + rng.normal(0.0, 0.5, x.size)
    design = np.column_stack([x, np.ones_like(x)])
    fit, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ fit
    covariance = np.linalg.inv(design.T @ design) * (residual @ residual) / (x.size - 2)
    errors = standard_errors(lambda p: p[0] * x + p[1] - y, list(fit), [True, True])
    assert errors[0] == pytest.approx(np.sqrt(covariance[0, 0]) / fit[0], rel=1e-4)
    assert errors[1] == pytest.approx(np.sqrt(covariance[1, 1]) / fit[1], rel=1e-4)
    fixed = standard_errors(lambda p: p[0] * x + p[1] - y, list(fit), [True, False])  # the intercept held: the slope alone
    assert set(fixed) == {0} and fixed[0] < errors[0]
    assert standard_errors(lambda p: p[0] * x - y, [2.0], [False]) == {}


def test_the_slope_of_a_curve_is_the_delta_method_of_b_c_d():
    """y = B C D x: only the product is determined; B, C, D alone are not, their product is, tightly."""
    rng = np.random.default_rng(4)
    x = np.linspace(-1.0, 1.0, 300)
    y = 6.0 * x + rng.normal(0.0, 0.05, x.size)
    values = [2.0, 1.5, 2.0, 0.0]  # B C D = 6, E unused
    errors = standard_errors(lambda p: p[0] * p[1] * p[2] * x - y, values, [True, False, True, False], curves=(0,))
    line = standard_errors(lambda p: p[0] * x - y, [6.0], [True])
    dof = np.sqrt((x.size - 1) / (x.size - 2))  # two values fitted (B and D, collinear) against the line's one
    assert errors[("slope", 0)] == pytest.approx(line[0] * dof, rel=1e-4)
