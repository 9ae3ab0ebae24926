"""What a least-squares fit determines: standard errors from its Jacobian, and what `vestim fit-tyre` identified of each axle (:mod:`vestim.analysis.identify`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative step of the finite differences of the Jacobian (of the value, not below 1e-3 absolute).
JACOBIAN_STEP = 1e-6


@dataclass(frozen=True)
class AxleIdentification:
    """What a drive identified of one axle's lateral curve."""

    slip_range: float  # the 95th percentile of |sin(alpha)| on the fit samples [-]
    fitted: tuple  # the curve's values fitted: ("B", "C", "D", "E"), or () where the drive does not excite the axle (the file's curve)
    reason: str  # why the curve is the file's, or what to mind in the fit (values at bounds, a peak beyond the slips driven)
    standard_error: dict  # fitted value (and "B C D", the slope) -> its standard error relative to the value [-]

    def summary(self) -> str:
        errors = ", ".join(f"{name} +-{100 * error:.2g}%" for name, error in self.standard_error.items())
        what = "B, C, D, E fitted" if self.fitted else "the vehicle file's curve kept"
        return f"slip |sin(alpha)| up to {self.slip_range:.3g}: {what}" + (f" ({self.reason})" if self.reason else "") + (f"; standard errors {errors}" if errors else "")


def standard_errors(residuals, values, free, curves=()) -> dict:
    """Standard errors, relative to each value, of a least-squares fit at ``values`` (the Gauss-Newton covariance).

    ``residuals(vector)`` gives the fit's residuals of a full parameter vector; ``free`` marks
    the fitted values.  Returns position -> relative error of each fitted value, and, for each
    ``first`` of ``curves`` (where a Magic Formula curve's ``B, C, D, E`` start) whose B is
    fitted, ``("slope", first)`` -> the relative error of its slope ``B C D`` (the delta method).
    The residual variance is their mean square over the degrees of freedom; the Jacobian is taken
    by forward differences.
    """
    fitted = [int(position) for position in np.flatnonzero(free)]
    if not fitted:
        return {}
    base = residuals(np.array(values, dtype=float))
    columns = []
    for position in fitted:
        step = JACOBIAN_STEP * max(abs(values[position]), 1e-3)
        moved = np.array(values, dtype=float)
        moved[position] += step
        columns.append((residuals(moved) - base) / step)
    jacobian = np.column_stack(columns)
    variance = float(base @ base) / max(base.size - jacobian.shape[1], 1)
    covariance = np.linalg.pinv(jacobian.T @ jacobian) * variance
    errors = {position: float(math.sqrt(max(covariance[index, index], 0.0)) / max(abs(values[position]), 1e-12)) for index, position in enumerate(fitted)}
    for first in curves:
        if first in fitted:
            gradient = np.zeros(len(fitted))  # of log(B C D): 1/B, 1/C, 1/D for the fitted ones
            for offset in range(3):
                if first + offset in fitted:
                    gradient[fitted.index(first + offset)] = 1.0 / values[first + offset]
            errors[("slope", first)] = float(math.sqrt(max(gradient @ covariance @ gradient, 0.0)))
    return errors
