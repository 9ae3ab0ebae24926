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
``mu-step``
    12 s from 25 m/s, three lane changes (1.5 deg peak) in [1, 3], [4.5, 7.5] and [9, 11] s;
    at t = 6 s, in the middle of the second, every wheel steps from mu = 1.0 to 0.5.  The
    observer is told 1.0 throughout (nothing): it must estimate the friction.
``wet``
    15 s from 25 m/s on mu = 0.6: a lane change, braking and accelerating, a second lane
    change while braking, using up to about 70% of the grip.  The observer is told 1.0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from vestim.checks import is_number
from vestim.errors import InputError, shown
from vestim.layout import IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
from vestim.physics.params import DEFAULT_GAINS, ObserverGains, Vehicle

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


#: The recorded columns of the truth plant (sensors and states): not finite, the run is refused (:meth:`SimulationResult.check_finite_truth`).
TRUTH_COLUMNS = ("ax", "ay", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "vx", "vy")
#: Most plant steps one simulation may take (about a minute per 10^7 steps of the paper's plant and observer): a smaller step is refused up front.
MAX_PLANT_STEPS = 10**8
#: Largest plant step [s].
MAX_PLANT_STEP = 0.01


def check_plant_step(dt, duration: float, what: str = "the scenario") -> float:
    """``dt`` if it is a plant step a run of ``duration`` [s] can take: a finite number in (0, :data:`MAX_PLANT_STEP`] s and at most :data:`MAX_PLANT_STEPS` steps.

    Anything else is an :class:`~vestim.errors.InputError` (one line), before anything is
    simulated or written; ``what`` names the run in it.
    """
    if not (is_number(dt) and 0.0 < dt <= MAX_PLANT_STEP):
        raise InputError(f"plant step dt must be a number in (0, {MAX_PLANT_STEP:g}] s, got {dt!r}")
    steps = duration / dt
    if not steps <= MAX_PLANT_STEPS:
        raise InputError(
            f"plant step dt = {dt:g} s is too small for {what} ({duration:g} s): {steps:.3g} steps, at most {MAX_PLANT_STEPS:.0e} "
            f"(dt >= {duration / MAX_PLANT_STEPS:.3g} s)"
        )  # fmt: skip
    return float(dt)


def check_finite_truth(columns: dict, scenario_name: str) -> None:
    """An :class:`~vestim.errors.InputError` (one line) when a run's simulated truth (``columns``) is not finite: the plant diverged, and no error against it means anything.

    Raised before anything is written, naming the first time a truth column
    (:data:`TRUTH_COLUMNS`) is not finite; implausible vehicle parameters (a mass of 1e30 kg)
    are the usual cause.
    """
    t = np.asarray(columns["t"])
    broken = np.zeros(t.shape, dtype=bool)
    for name in TRUTH_COLUMNS:
        broken |= ~np.isfinite(np.asarray(columns[name], dtype=float))
    if broken.any():
        first = int(np.argmax(broken))
        raise InputError(
            f"the simulated truth of scenario '{shown(scenario_name)}' is not finite from t = {t[first]:.4g} s (the plant diverged): "
            "check the vehicle's parameters (mass, inertia, tyres) and the plant step"
        )  # fmt: skip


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
    observer_told_friction: float | None = None  # -, the friction the observer is told on every wheel whatever the road (None: the road's)
    friction: str = "known"  # the default of --friction: "known" (the friction told) or "estimate" (adapted online)
    gains: ObserverGains = DEFAULT_GAINS  # tuned for the default vehicle
    condition: tuple[float, float] | None = None  # (start, end) [s] of an edge scenario's hard part

    def check_plant_step(self, dt) -> float:
        """:func:`check_plant_step` for a run of this scenario: ``dt`` as a float, or an :class:`~vestim.errors.InputError` naming the scenario."""
        return check_plant_step(dt, self.duration, f"scenario '{shown(self.name)}'")

    def input_table(self) -> np.ndarray:
        """The inputs on the uniform grid of :data:`INPUT_TABLE_STEP`, covering the duration."""
        count = int(round(self.duration / INPUT_TABLE_STEP)) + 2
        return np.ascontiguousarray(self.inputs(np.arange(count) * INPUT_TABLE_STEP))


def _table(t: np.ndarray, steer=0.0, drive_front=0.0, drive_rear=0.0, brake_front=0.0, brake_rear=0.0, mu=1.0) -> np.ndarray:
    """An input table from per-axle profiles (arrays over ``t`` or constants): the same left and right."""
    table = np.zeros((t.shape[0], INPUT_SIZE))
    table[:, IN_STEER] = steer
    for column, front, rear in ((IN_TORQUE, drive_front, drive_rear), (IN_BRAKE, brake_front, brake_rear)):
        table[:, column] = table[:, column + 1] = front
        table[:, column + 2] = table[:, column + 3] = rear
    table[:, IN_MU : IN_MU + 4] = mu
    return table


def standstill_start_inputs(t: np.ndarray) -> np.ndarray:
    """Standing 1 s, then pulling away on the front wheels (400 N m each), a gentle curve from 5 s."""
    return _table(t, steer=0.03 * smooth_step(t, 5.0, 1.0), drive_front=400.0 * smooth_step(t, 1.0, 0.3))


def standstill_stop_inputs(t: np.ndarray) -> np.ndarray:
    """From 15 m/s braking (front 1000, rear 400 N m) to a stop, standing, then pulling away at 7 s."""
    braking = pulse(t, 1.0, 7.0, 0.2)
    return _table(t, drive_front=400.0 * smooth_step(t, 7.0, 0.3), brake_front=1000.0 * braking, brake_rear=400.0 * braking)


def reverse_inputs(t: np.ndarray) -> np.ndarray:
    """Reversing on the front wheels with a steering sweep, braking to a stop, then driving forwards."""
    steer = lane_change(t, 2.0, 3.0, 0.15)
    braking = pulse(t, 4.5, 7.0, 0.2)
    drive = -300.0 * pulse(t, 0.5, 4.5, 0.3) + 300.0 * smooth_step(t, 7.0, 0.3)
    return _table(t, steer=steer, drive_front=drive, brake_front=600.0 * braking, brake_rear=300.0 * braking)


def locked_wheel_inputs(t: np.ndarray) -> np.ndarray:
    """Hard braking from 25 m/s in [1, 2.5] s with the front-left brake far beyond what its tyre holds."""
    braking = pulse(t, 1.0, 2.5, 0.05)
    table = _table(t, steer=lane_change(t, 4.0, 2.0, np.deg2rad(1.5)), brake_front=900.0 * braking, brake_rear=400.0 * braking)
    table[:, IN_BRAKE] = 3000.0 * braking
    return table


def wheel_spin_inputs(t: np.ndarray) -> np.ndarray:
    """Full throttle on the front wheels from 8 m/s in [1, 2] s: both spin; then a lane change."""
    return _table(t, steer=lane_change(t, 4.0, 2.0, np.deg2rad(3.0)), drive_front=1200.0 * pulse(t, 1.0, 2.0, 0.1))


def low_speed_steer_inputs(t: np.ndarray) -> np.ndarray:
    """At 3 m/s, 0.5 rad (29 deg) of road-wheel steer in [1, 6] s: a parking-lot circle."""
    return _table(t, steer=0.5 * pulse(t, 1.0, 6.0, 0.5), drive_front=40.0)


def mu_step_inputs(t: np.ndarray) -> np.ndarray:
    """Three lane changes at 25 m/s; all wheels step from mu = 1.0 to 0.5 at t = 6 s, in the middle of the second."""
    steer = lane_change(t, 1.0, 2.0, np.deg2rad(1.5)) + lane_change(t, 4.5, 3.0, np.deg2rad(1.5)) + lane_change(t, 9.0, 2.0, np.deg2rad(1.5))
    return _table(t, steer=steer, mu=np.where(t < MU_STEP_TIME, 1.0, MU_STEP_LOW)[:, None])


def wet_inputs(t: np.ndarray) -> np.ndarray:
    """On mu = 0.6 from 25 m/s: a lane change, braking then accelerating, a second lane change while braking gently."""
    steer = lane_change(t, 1.0, 2.0, np.deg2rad(2.2)) + lane_change(t, 8.0, 3.0, np.deg2rad(2.2))
    braking = pulse(t, 4.0, 5.0, 0.1)
    accelerating = pulse(t, 5.0, 6.0, 0.1)
    gentle = smooth_step(t, 7.0, 0.3)
    return _table(t, steer=steer, drive_front=350.0 * accelerating, brake_front=650.0 * braking + 100.0 * gentle, brake_rear=320.0 * braking + 50.0 * gentle, mu=WET_FRICTION)


#: The `mu-step` scenario's step: when [s] and to what friction.
MU_STEP_TIME = 6.0
MU_STEP_LOW = 0.5
#: The `wet` scenario's road friction.
WET_FRICTION = 0.6
#: Initial state of `mu-step` and `wet` (truth and observer): 25 m/s straight ahead.
ROAD_START = (25.0, 0.0, 0.0)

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
        *(
            Scenario(
                name=name, summary=summary, duration=duration, inputs=inputs, truth_initial=ROAD_START, observer_initial=ROAD_START,
                observer_told_friction=1.0, friction="estimate",
            )  # fmt: skip
            for name, summary, duration, inputs in (
                ("mu-step", "three lane changes at 25 m/s, all wheels mu 1.0 -> 0.5 at t = 6 s; the observer is told 1.0 (friction estimated)", 12.0, mu_step_inputs),
                ("wet", "mu 0.6 at 25 m/s: lane changes, braking and accelerating (~70% of the grip); the observer is told 1.0 (friction estimated)", 15.0, wet_inputs),
            )
        ),
        *(
            Scenario(name=name, summary=summary, duration=duration, inputs=inputs, truth_initial=start, observer_initial=start, condition=condition)
            for name, summary, duration, inputs, start, condition in (
                ("standstill-start", "edge: from standstill, pulling away on the front wheels (low-speed part [0, 4] s)", 10.0, standstill_start_inputs, (0.0, 0.0, 0.0), (0.0, 4.0)),
                ("standstill-stop", "edge: braking from 15 m/s to a stop, standing, pulling away at 7 s (slow part [2.5, 8] s)", 12.0, standstill_stop_inputs, (15.0, 0.0, 0.0), (2.5, 8.0)),
                ("reverse", "edge: reversing to -4 m/s with a steering sweep, stop, drive forwards (reverse [0.5, 7] s)", 12.0, reverse_inputs, (0.0, 0.0, 0.0), (0.5, 7.0)),
                ("locked-wheel", "edge: hard braking from 25 m/s, front-left wheel locked in [1, 2.5] s, then a lane change", 8.0, locked_wheel_inputs, (25.0, 0.0, 0.0), (1.0, 2.5)),
                ("wheel-spin", "edge: full throttle from 8 m/s, both front wheels spinning in [1, 2] s, then a lane change", 8.0, wheel_spin_inputs, (8.0, 0.0, 0.0), (1.0, 2.0)),
                ("low-speed-steer", "edge: 29 deg of road-wheel steer at 3 m/s in [1, 6] s (a parking-lot circle)", 10.0, low_speed_steer_inputs, (3.0, 0.0, 0.0), (1.0, 6.0)),
            )
        ),
    )
}
