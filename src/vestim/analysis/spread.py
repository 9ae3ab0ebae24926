"""The uncertain quantities of a Monte Carlo sweep: spread files, seeded draws, one run's observer.

A :class:`Spread` says how each uncertain quantity is drawn (uniform or normal, relative or
absolute); every run draws them from its own seed, so a run's numbers depend only on
``(scenario, spread, run seed)``.  The spread file format is in ``docs/sweep.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vestim.checks import first_unknown, is_number, read_toml, single_table
from vestim.errors import InputError
from vestim.simulation.sensors import esp

#: Quantities a spread may set, and what they act on.
VEHICLE_QUANTITIES = ("mass", "yaw_inertia", "lf", "lr", "track_front", "track_rear", "cg_height", "wheel_radius")
OTHER_QUANTITIES = ("friction", "initial_vx", "initial_vy", "initial_yaw_rate", "noise")
QUANTITIES = VEHICLE_QUANTITIES + OTHER_QUANTITIES

@dataclass(frozen=True)
class Distribution:
    """How one uncertain quantity is drawn: uniform [low, high] or normal (mean, std).

    ``relative``: the draw ``x`` makes the value ``nominal * (1 + x)``; otherwise it is added
    (``nominal + x``; for the initial state, to the scenario's observer state).
    """

    kind: str  # "uniform" or "normal"
    relative: bool
    low: float = 0.0
    high: float = 0.0
    mean: float = 0.0
    std: float = 0.0

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(rng.normal(self.mean, self.std))


@dataclass(frozen=True)
class Spread:
    """The uncertain quantities of a sweep, drawn in the fixed order of :data:`QUANTITIES`."""

    quantities: dict = field(default_factory=dict)  # name -> Distribution
    source: str = "<default>"

    def sample(self, seed: int) -> dict:
        """The draws of one run: quantity -> the draw (a relative factor - 1 or an offset)."""
        # each quantity draws from its own stream (seed, quantity): adding a quantity to a
        # spread does not change the others' draws
        return {
            name: self.quantities[name].draw(np.random.default_rng([seed, QUANTITIES.index(name)]))
            for name in QUANTITIES
            if name in self.quantities
        }


def default_spread() -> Spread:
    """The paper's +-15% vehicle parameters (not the wheel radius), friction -20..+10%, ESP noise as is.

    The initial error is the scenario's (the paper's); the noise factor is 0 (exactly the ESP levels).
    """
    uniform = lambda low, high: Distribution(kind="uniform", relative=True, low=low, high=high)  # noqa: E731
    quantities = {name: uniform(-0.15, 0.15) for name in VEHICLE_QUANTITIES if name != "wheel_radius"}
    quantities["friction"] = uniform(-0.2, 0.1)
    return Spread(quantities=quantities, source="<default spread>")


def load_spread(path: str | Path) -> Spread:
    """Read a spread file: one ``[spread.<quantity>]`` table each (see docs/sweep.md)."""
    path = Path(path)
    tables = single_table(read_toml(path, "spread file"), path, "spread", "[spread.<quantity>] tables")
    quantities = {}
    for name, table in tables.items():
        where = f"{path}: spread.{name}"
        if name not in QUANTITIES:
            raise InputError(f"{where}: unknown quantity (known: {', '.join(QUANTITIES)})")
        if not isinstance(table, dict):
            raise InputError(f"{where} must be a table")
        kind = table.get("distribution")
        allowed = {"distribution", "relative", "low", "high"} if kind == "uniform" else {"distribution", "relative", "mean", "std"}
        if kind not in ("uniform", "normal"):
            raise InputError(f"{where}: distribution must be \"uniform\" or \"normal\", got {kind!r}")
        unknown = first_unknown(table, allowed)
        if unknown is not None:
            raise InputError(f"{where}: unknown key '{unknown}' for a {kind} distribution")
        relative = table.get("relative", name in VEHICLE_QUANTITIES + ("friction", "noise"))
        if not isinstance(relative, bool):
            raise InputError(f"{where}: relative must be true or false")
        numbers = {}
        for key in allowed - {"distribution", "relative"}:
            if key not in table:
                raise InputError(f"{where}: missing key '{key}'")
            value = table[key]
            if not is_number(value):
                raise InputError(f"{where}: {key} must be a number, got {value!r}")
            numbers[key] = float(value)
        if kind == "uniform" and not numbers["low"] <= numbers["high"]:
            raise InputError(f"{where}: low must not exceed high")
        if kind == "normal" and numbers["std"] < 0:
            raise InputError(f"{where}: std must be >= 0")
        if relative and min(numbers.get("low", numbers.get("mean", 0) - 4 * numbers.get("std", 0)), 0) <= -1.0:
            raise InputError(f"{where}: a relative draw must stay above -1 (the value would change sign)")
        quantities[name] = Distribution(kind=kind, relative=relative, **numbers)
    return Spread(quantities=quantities, source=str(path))


def run_seed(seed: int, run_index: int) -> int:
    """The seed of run ``run_index`` of a sweep: the ``run_index``-th independent stream of the root ``seed``.

    The child ``SeedSequence(seed).spawn(n)[run_index]`` is, made alone (without the ``n`` - 1
    others): a run's seed costs the same whatever the number of runs.
    """
    child = np.random.SeedSequence(seed, spawn_key=(run_index,))
    return int(child.generate_state(1, dtype=np.uint32)[0])


def run_seeds(seed: int, runs: int) -> list[int]:
    """The seed of each run of a sweep (:func:`run_seed`): independent streams of one root seed (numpy SeedSequence)."""
    return [run_seed(seed, index) for index in range(runs)]


@dataclass(frozen=True)
class RunSetup:
    """What one run's observer knows: its vehicle, friction factor, initial state; and the sensor model."""

    vehicle: object  # the observer's Vehicle
    friction: float  # factor on the true friction
    initial: tuple  # (vx, vy, r)
    sensors: object  # SensorModel
    draws: dict  # the sampled values


def setup_run(scenario, vehicle, spread: Spread, run_seed: int) -> RunSetup:
    """Apply one run's draws to the scenario's observer."""
    draws = spread.sample(run_seed)
    base = scenario.observer_vehicle(vehicle)
    changes = {}
    for name in VEHICLE_QUANTITIES:
        if name in draws:
            nominal = getattr(base, name)
            changes[name] = nominal * (1.0 + draws[name]) if spread.quantities[name].relative else nominal + draws[name]
    observer_vehicle = base.replace(**changes) if changes else base
    friction = scenario.observer_friction
    if "friction" in draws:
        friction = friction * (1.0 + draws["friction"]) if spread.quantities["friction"].relative else friction + draws["friction"]
    initial = list(scenario.observer_initial)
    for index, name in enumerate(("initial_vx", "initial_vy", "initial_yaw_rate")):
        if name in draws:
            initial[index] = initial[index] * (1.0 + draws[name]) if spread.quantities[name].relative else initial[index] + draws[name]
    noise = esp(seed=run_seed)
    if "noise" in draws:
        factor = 1.0 + draws["noise"] if spread.quantities["noise"].relative else draws["noise"]
        noise = type(noise)(noise={k: max(v * factor, 0.0) for k, v in noise.noise.items()}, seed=run_seed, name="esp-scaled")
    if friction <= 0:
        raise InputError(f"run seed {run_seed}: the sampled friction factor {friction:.3g} is not positive")
    return RunSetup(vehicle=observer_vehicle, friction=friction, initial=tuple(initial), sensors=noise, draws=draws)
