"""The friction estimate over the envelope: where it is observable, and what an estimation error does to it.

The adaptation law (:mod:`vestim.estimators.friction`, docs/friction.md) fits ``theta`` to
``I_z dr/dt = theta phi(x_hat)`` with ``phi = M_z(x_hat; told friction)``.  With the estimate
right (``x_hat = x``) and the model right, ``V = theta~^2 / 2`` never grows
(docs/friction.md, F7): that part needs no numbers.  What
the numbers say is where the assumptions fail:

- **observability**: the fraction of the envelope's operating points where the yaw moment
  ``|phi|`` reaches the excitation gate (below it ``theta`` is frozen);
- **bias from the state error**: the law regresses on ``phi(x_hat)``, so a lateral-velocity
  error ``vy~`` gives ``theta`` the relative bias ``phi(x) / phi(x - vy~) - 1``; its median and
  90th percentile at the envelope's ``error_vy``, over the points observable at both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vestim.analysis.stability.envelope import Envelope
from vestim.analysis.stability.operating_points import sample_operating_points
from vestim.estimators.smo_equations import estimated_forces
from vestim.layout import E_VY
from vestim.physics.adaptation import DEFAULT_FRICTION, FrictionAdaptation
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import Vehicle

#: Operating points of the friction analysis, and its seed.
FRICTION_POINTS = 4000
FRICTION_SEED = 16


@dataclass(frozen=True)
class FrictionObservability:
    """Where the friction is observable over an envelope, and its bias from a lateral-velocity error."""

    excitation: float  # N m, the gate
    observable_fraction: float  # -, of the operating points with |phi| > excitation
    median_moment: float  # N m, median |phi| over all points
    error_vy: float  # m/s, the lateral-velocity error the bias is evaluated at
    bias_median: float  # -, median relative bias of theta over the observable points
    bias_p90: float  # -, 90th percentile


def friction_observability(vehicle: Vehicle, envelope: Envelope, settings: FrictionAdaptation = DEFAULT_FRICTION, count: int = FRICTION_POINTS) -> FrictionObservability:
    """The friction's observability and bias over ``envelope`` (see the module docstring)."""
    rng = np.random.default_rng(FRICTION_SEED)
    states, rows = sample_operating_points(vehicle, envelope, count, rng)
    params = kernel_parameters(vehicle)
    unit = unit_scratch()
    moment = np.empty(count)
    shifted = np.empty(count)
    for k in range(count):
        moment[k] = estimated_forces(params.vehicle, params.tyre, states[k], rows[k], unit)[2]
        wrong = states[k].copy()
        wrong[E_VY] -= envelope.error_vy
        shifted[k] = estimated_forces(params.vehicle, params.tyre, wrong, rows[k], unit)[2]
    observable = (np.abs(moment) > settings.excitation) & (np.abs(shifted) > settings.excitation)
    bias = np.abs(moment[observable] / shifted[observable] - 1.0)  # theta fitted on phi(x_hat) where the data follow phi(x)
    return FrictionObservability(
        excitation=settings.excitation, observable_fraction=float(observable.mean()), median_moment=float(np.median(np.abs(moment))),
        error_vy=float(envelope.error_vy), bias_median=float(np.median(bias)) if bias.size else float("nan"),
        bias_p90=float(np.percentile(bias, 90)) if bias.size else float("nan"),
    )  # fmt: skip


def friction_lines(result: FrictionObservability) -> list[str]:
    """The report's lines on the friction estimate."""
    return [
        "Friction estimate (--friction estimate; docs/friction.md): with the state and the model right, |theta - theta*| never grows (F7).",
        f"  observable (|M_z/theta| > {result.excitation:g} N m) at {100 * result.observable_fraction:.0f}% of the envelope's points "
        f"(median |M_z/theta| {result.median_moment:.0f} N m); elsewhere theta is frozen.",
        f"  a vy error of {result.error_vy:g} m/s biases theta by {100 * result.bias_median:.0f}% (median) / {100 * result.bias_p90:.0f}% (p90) "
        "at the observable points: the estimate needs the observer converged (the convergence gate), which this analysis does not prove.",
    ]
