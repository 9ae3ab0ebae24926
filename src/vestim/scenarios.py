"""Named scenarios, as data: input profiles, initial states, what the observer knows.

The paper's figures 4-6 (steering, torques, friction) are lost; the profiles below are
our reconstruction of section 4.2's text, kept as hard as it says while physically
sane (no spin-out, no locked wheel, vx above 10 m/s).  See ``docs/scenarios.md``.

``paper``
    15 s from 27.78 m/s (100 km/h).  A lane change to the left in [0.5, 2.5] s (one
    sine period of road-wheel steer, 1.5 deg peak: about 4 m sideways, |ay| up to
    3.2 m/s^2); in [4, 5] s braking on all wheels (front 700 N m, rear 350 N m each,
    about 4.4 m/s^2), in [5, 6] s accelerating on the front wheels (500 N m each);
    0.1 s cosine ramps.  At t = 6 s the right wheels step onto mu = 0.5 (left stays
    1.0); from 6.5 s the car brakes to the end with the same torque left and right
    (front 200 N m, rear 100 N m: "select-low", as an ABS does on a mu-split, so that
    the low side does not lock) and makes a second lane change in [8, 11] s (1.5 deg
    peak, |ay| up to 3.3 m/s^2, sideslip up to 3.8 deg).  vx stays above 14 m/s.
``paper-params``
    As ``paper``; the observer's mass, yaw inertia, lf, lr, track widths and CG height
    are 15% larger than the truth's (the wheel radius and the tyre are not perturbed:
    a 15% radius error biases vx by 15% by construction), gains retuned
    (:data:`PAPER_PARAMS_GAINS`).
``paper-mu``
    As ``paper``; the friction the observer assumes is 20% lower on all wheels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from vestim.errors import InputError
from vestim.params import DEFAULT_GAINS, ObserverGains, Vehicle
from vestim.plant import IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE

#: Spacing of the input tables [s]; inputs are linear in between.
INPUT_TABLE_STEP = 1e-3
#: The paper's initial states (eq 65 and erratum 8): truth and observer, (vx, vy, r).
PAPER_TRUTH_INITIAL = (27.78, 0.0, 0.0)
PAPER_OBSERVER_INITIAL = (22.22, 0.5, 0.5)
#: Parameters the `paper-params` scenario perturbs in the observer, and by how much.
PAPER_PARAMETER_FACTOR = 1.15
PAPER_PERTURBED_PARAMETERS = ("mass", "yaw_inertia", "lf", "lr", "track_front", "track_rear", "cg_height")
#: Friction factor the `paper-mu` observer applies to the true friction.
PAPER_FRICTION_FACTOR = 0.8


def smooth_step(t: np.ndarray, start: float, duration: float) -> np.ndarray:
    """0 before ``start``, 1 after ``start + duration``, a cosine ramp between."""
    phase = np.clip((t - start) / duration, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * phase)


def pulse(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """1 on [start + ramp, end - ramp], cosine ramps up and down, 0 outside."""
    return smooth_step(t, start, ramp) - smooth_step(t, end - ramp, ramp)


def lane_change(t: np.ndarray, start: float, period: float, amplitude: float) -> np.ndarray:
    """One full sine period of steer, ``amplitude`` [rad] peak, a lane change to the left."""
    inside = (t >= start) & (t <= start + period)
    return np.where(inside, amplitude * np.sin(2.0 * np.pi * (t - start) / period), 0.0)


def paper_inputs(t: np.ndarray) -> np.ndarray:
    """Input table of the paper scenario (steer, torques fl..rr, mu fl..rr) at times ``t``."""
    table = np.zeros((t.shape[0], INPUT_SIZE))
    table[:, IN_STEER] = lane_change(t, 0.5, 2.0, np.deg2rad(1.5)) + lane_change(t, 8.0, 3.0, np.deg2rad(1.5))
    braking = pulse(t, 4.0, 5.0, 0.1)
    accelerating = pulse(t, 5.0, 6.0, 0.1)
    split_braking = smooth_step(t, 6.5, 0.3)
    torque_front = -700.0 * braking + 500.0 * accelerating - 200.0 * split_braking
    torque_rear = -350.0 * braking - 100.0 * split_braking
    table[:, IN_TORQUE : IN_TORQUE + 4] = np.column_stack((torque_front, torque_front, torque_rear, torque_rear))
    right_mu = np.where(t < 6.0, 1.0, 0.5)
    table[:, IN_MU : IN_MU + 4] = np.column_stack((np.ones_like(t), right_mu, np.ones_like(t), right_mu))
    return table


def _same_vehicle(vehicle: Vehicle) -> Vehicle:
    return vehicle


def paper_parameter_error(vehicle: Vehicle) -> Vehicle:
    """The observer's vehicle of `paper-params`: the listed parameters 15% larger."""
    return vehicle.replace(
        **{name: getattr(vehicle, name) * PAPER_PARAMETER_FACTOR for name in PAPER_PERTURBED_PARAMETERS}
    )


@dataclass(frozen=True)
class Scenario:
    """A named simulation: inputs, initial states, and what the observer knows."""

    name: str
    summary: str  # one line for `vestim scenarios`
    duration: float  # s
    inputs: Callable[[np.ndarray], np.ndarray]  # times [s] -> input table (n, INPUT_SIZE)
    truth_initial: tuple[float, float, float] = PAPER_TRUTH_INITIAL  # vx [m/s], vy [m/s], r [rad/s]
    observer_initial: tuple[float, float, float] = PAPER_OBSERVER_INITIAL
    observer_vehicle: Callable[[Vehicle], Vehicle] = field(default=_same_vehicle)  # truth vehicle -> observer's
    observer_friction: float = 1.0  # factor on the true friction, the friction the observer assumes
    gains: ObserverGains = DEFAULT_GAINS  # tuned for the default vehicle

    def input_table(self) -> np.ndarray:
        """The inputs on the uniform grid of :data:`INPUT_TABLE_STEP`, covering the duration."""
        count = int(round(self.duration / INPUT_TABLE_STEP)) + 2
        return np.ascontiguousarray(self.inputs(np.arange(count) * INPUT_TABLE_STEP))


#: Gains retuned for a 15% parameter error (the paper's Table 2 idea): see docs/scenarios.md.
PAPER_PARAMS_GAINS = DEFAULT_GAINS.replace(k_vx=20.0, k_vy=10.0, eta_force=200.0, eta_yaw=0.005)

SCENARIOS: dict[str, Scenario] = {
    scenario.name: scenario
    for scenario in (
        Scenario(
            name="paper",
            summary="15 s: lane change, braking then accelerating [4, 6] s, mu-split from 6 s with a lane change while braking",
            duration=15.0,
            inputs=paper_inputs,
        ),
        Scenario(
            name="paper-params",
            summary="paper, observer's mass, yaw inertia, lf, lr, tracks, CG height +15% (gains retuned)",
            duration=15.0,
            inputs=paper_inputs,
            observer_vehicle=paper_parameter_error,
            gains=PAPER_PARAMS_GAINS,
        ),
        Scenario(
            name="paper-mu",
            summary="paper, friction known to the observer 20% low on all wheels",
            duration=15.0,
            inputs=paper_inputs,
            observer_friction=PAPER_FRICTION_FACTOR,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``, or an :class:`InputError` listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f"unknown scenario '{name}' (known: {', '.join(SCENARIOS)})") from None
