"""Scenario files (TOML): a user's own scenario, validated, as a :class:`~vestim.simulation.scenarios.Scenario`; any scenario by name or file (:func:`get_scenario`).

The format is in :func:`load_scenario_file` and ``docs/scenarios.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vestim.checks import first_unknown, is_number
from vestim.errors import InputError
from vestim.estimators.friction import FRICTION_KNOWN_MODE, FRICTION_MODES
from vestim.layout import IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
from vestim.simulation.scenarios import SCENARIOS, Scenario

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
SCENARIO_KEYS = (
    "name", "summary", "duration", "truth_initial", "observer_initial", "observer_friction", "observer_told_friction", "friction", "condition", "inputs",
)  # fmt: skip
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
        observer_told_friction = 1.0      # optional: the friction the observer is told on every wheel, whatever the road
        friction = "estimate"             # optional: the default of --friction (known or estimate; default known)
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
        told = data.get("observer_told_friction")
        told = None if told is None else _file_number(told, "observer_told_friction", *FRICTION_RANGE)
        friction = data.get("friction", FRICTION_KNOWN_MODE)
        if friction not in FRICTION_MODES:
            raise InputError(f"friction must be one of {', '.join(FRICTION_MODES)} (the default of --friction), got {friction!r}")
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
        observer_initial=observer_initial, observer_friction=observer_friction, observer_told_friction=told, friction=friction, condition=condition,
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


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``, or the scenario file ``name`` (``*.toml``), or an :class:`InputError`."""
    if str(name).endswith(".toml"):
        return load_scenario_file(name)
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f"unknown scenario '{name}' (known: {', '.join(SCENARIOS)}; or a scenario file *.toml)") from None
