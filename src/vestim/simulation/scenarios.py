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

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from vestim.checks import first_unknown, is_number
from vestim.errors import InputError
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
    condition: tuple[float, float] | None = None  # (start, end) [s] of an edge scenario's hard part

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


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``, or the scenario file ``name`` (``*.toml``), or an :class:`InputError`."""
    if str(name).endswith(".toml"):
        return load_scenario_file(name)
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f"unknown scenario '{name}' (known: {', '.join(SCENARIOS)}; or a scenario file *.toml)") from None


# --- scenario files --------------------------------------------------------------------------

#: Longest scenario a file may ask for [s].
MAX_DURATION = 3600.0
#: Largest |steer| of a scenario file [rad] (the estimators' plausibility bound).
MAX_STEER = 1.2
#: Largest |drive| or brake torque of a scenario file [N m].
MAX_TORQUE = 20_000.0
#: Friction range of a scenario file.
FRICTION_RANGE = (0.05, 3.0)
#: Top-level keys of a scenario file.
SCENARIO_KEYS = ("name", "summary", "duration", "truth_initial", "observer_initial", "observer_friction", "condition", "inputs")
#: Input keys of a scenario file: per axle / side and per wheel, and the table column of each wheel.
_WHEEL_GROUPS = {
    "drive": (IN_TORQUE, {"front": (0, 1), "rear": (2, 3)}),
    "brake": (IN_BRAKE, {"front": (0, 1), "rear": (2, 3)}),
    "mu": (IN_MU, {"left": (0, 2), "right": (1, 3)}),
}
_WHEEL_NAMES = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class TableInputs:
    """Inputs from breakpoints: linear between them, held after the last (picklable)."""

    t: np.ndarray  # s, strictly increasing, first 0
    table: np.ndarray  # (len(t), INPUT_SIZE)

    def __call__(self, times: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(times, self.t, self.table[:, column]) for column in range(INPUT_SIZE)])


def _file_number(value, where: str, low: float = -math.inf, high: float = math.inf) -> float:
    if not is_number(value) or not low <= value <= high:
        bounds = "" if (low, high) == (-math.inf, math.inf) else f" in [{low:g}, {high:g}]"
        raise InputError(f"{where} must be a finite number{bounds}, got {value!r}")
    return float(value)


def _file_state(value, where: str) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise InputError(f"{where} must be [vx, vy, yaw_rate], got {value!r}")
    return tuple(_file_number(item, f"{where}[{index}]", -100.0, 100.0) for index, item in enumerate(value))


def _profile(value, count: int, where: str, low: float, high: float) -> np.ndarray:
    """A constant or a list of ``count`` numbers as an array over the breakpoints."""
    if isinstance(value, list):
        if len(value) != count:
            raise InputError(f"{where} has {len(value)} values, inputs.t has {count}")
        return np.array([_file_number(item, f"{where}[{index}]", low, high) for index, item in enumerate(value)])
    return np.full(count, _file_number(value, where, low, high))


def load_scenario_file(path) -> Scenario:
    """A :class:`Scenario` from a scenario file (TOML), validated; errors name the file and key.

    Format (SI units, radians, ISO 8855; every input optional: drive and brake 0, mu 1)::

        name = "my-drive"                 # default: the file's stem
        summary = "a lane change at 20 m/s"
        duration = 10.0                   # s
        truth_initial = [20.0, 0.0, 0.0]  # vx [m/s], vy [m/s], yaw rate [rad/s]
        observer_initial = [18.0, 0.0, 0.0]   # default: the truth's
        observer_friction = 1.0           # factor on the true friction the observer assumes
        condition = [2.0, 4.0]            # optional: the hard part, scored by `vestim reliability`-style tables
        [inputs]                          # breakpoints, linear in between, held after the last
        t = [0.0, 2.0, 3.0, 4.0, 10.0]    # s, from 0, strictly increasing
        steer = [0.0, 0.0, 0.03, -0.03, 0.0]  # rad, front road-wheel angle (a number: constant)
        drive_front = 0.0                 # N m per wheel (> 0 forwards); or drive_fl, drive_fr, ...
        brake_rear = [0, 0, 200, 200, 0]  # N m per wheel (>= 0); brake_front or brake_fl, ...
        mu_right = 0.5                    # road friction; mu (all), mu_left / mu_right or mu_fl, ...
    """
    from vestim.checks import read_toml

    path = Path(path)
    data = read_toml(path, "scenario file")
    unknown = first_unknown(data, SCENARIO_KEYS)
    if unknown is not None:
        raise InputError(f"{path}: unknown key '{unknown}' (known: {', '.join(SCENARIO_KEYS)})")
    try:
        name = data.get("name", path.stem)
        summary = data.get("summary", f"from {path.name}")
        for key, value in (("name", name), ("summary", summary)):
            if not isinstance(value, str) or not value.strip() or "\n" in value:
                raise InputError(f"{key} must be a one-line text")
        if "duration" not in data:
            raise InputError("missing key 'duration' [s]")
        duration = _file_number(data["duration"], "duration", 0.0, MAX_DURATION)
        if duration <= 0.0:
            raise InputError("duration must be > 0 s")
        if "truth_initial" not in data:
            raise InputError("missing key 'truth_initial' ([vx, vy, yaw_rate])")
        truth_initial = _file_state(data["truth_initial"], "truth_initial")
        observer_initial = _file_state(data["observer_initial"], "observer_initial") if "observer_initial" in data else truth_initial
        observer_friction = _file_number(data.get("observer_friction", 1.0), "observer_friction", 0.05, 3.0)
        condition = None
        if "condition" in data:
            window = data["condition"]
            if not isinstance(window, list) or len(window) != 2:
                raise InputError(f"condition must be [start, end] in s, got {window!r}")
            start, end = (_file_number(item, f"condition[{index}]", 0.0, duration) for index, item in enumerate(window))
            if not end > start:
                raise InputError("condition: end must be after start")
            condition = (start, end)
        inputs = _file_inputs(data.get("inputs", {}))
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    return Scenario(
        name=name.strip(), summary=summary.strip(), duration=duration, inputs=inputs, truth_initial=truth_initial,
        observer_initial=observer_initial, observer_friction=observer_friction, condition=condition,
    )  # fmt: skip


def _file_inputs(section) -> TableInputs:
    if not isinstance(section, dict):
        raise InputError("'inputs' must be a table ([inputs])")
    times = section.get("t", [0.0])
    if not isinstance(times, list) or not times:
        raise InputError("inputs.t must be a list of times [s]")
    t = np.array([_file_number(item, f"inputs.t[{index}]", 0.0, MAX_DURATION) for index, item in enumerate(times)])
    if t[0] != 0.0 or np.any(np.diff(t) <= 0.0):
        raise InputError("inputs.t must start at 0 and increase strictly")
    if t.size == 1:  # constant inputs: two equal rows
        t = np.array([0.0, MAX_DURATION])
        section = {key: (value * 2 if isinstance(value, list) else value) for key, value in section.items() if key != "t"}
    table = np.zeros((t.size, INPUT_SIZE))
    table[:, IN_MU : IN_MU + 4] = 1.0
    known = {"t", "steer"}
    if "steer" in section:
        table[:, IN_STEER] = _profile(section["steer"], t.size, "inputs.steer", -MAX_STEER, MAX_STEER)
    for group, (column, sides) in _WHEEL_GROUPS.items():
        low, high = (FRICTION_RANGE if group == "mu" else ((0.0, MAX_TORQUE) if group == "brake" else (-MAX_TORQUE, MAX_TORQUE)))
        keys = {group: (0, 1, 2, 3), **{f"{group}_{side}": wheels for side, wheels in sides.items()}, **{f"{group}_{w}": (i,) for i, w in enumerate(_WHEEL_NAMES)}}
        known |= set(keys)
        given = [key for key in keys if key in section]
        for key in given:
            for other in given:
                if key != other and set(keys[key]) & set(keys[other]):
                    raise InputError(f"inputs.{key} and inputs.{other} both set the same wheel")
            values = _profile(section[key], t.size, f"inputs.{key}", low, high)
            for wheel in keys[key]:
                table[:, column + wheel] = values
    unknown = first_unknown(section, known)
    if unknown is not None:
        raise InputError(f"unknown input 'inputs.{unknown}' (steer, drive_*, brake_*, mu_*: front/rear, left/right or fl, fr, rl, rr)")
    return TableInputs(t=t, table=table)
