"""The road-friction targets (docs/friction.md): every case for SMO, EKF and UKF, friction known beside estimated.

Run:

    python benchmarks/friction_targets.py [--commonroad-scales | --weave-settings]

Each case is simulated (plant step 1e-4 s, sensors at 1 kHz) and every estimator runs on the
same rows from the same start (the first sample: vx from the wheel speeds, vy = 0, r
measured), with the friction it is told (``known``) and estimated online (``estimate``,
the default settings).  Errors are RMSE over t >= 2 s.  The CommonRoad rows need the test
dependency commonroad-vehicle-models (``pip install '.[test]'``) and are left out without it.

``--commonroad-scales`` asks instead what a friction estimate could reach on the CommonRoad
drives at best: each estimator told the vehicle's friction scaled by a constant on the front
axle and another on the rear (a grid), the best single scale and the best pair by the worst of
the three drives, beside the scale the online estimate settles at (its mean over t >= 2 s); and
the scale each balance gives at the true state (least squares over t >= 2 s of the model's
forces at the CommonRoad truth against ``m a_y``, against ``I_z dr/dt`` (whole, and its
spread over 1 s windows) and against ``m a_x`` where the car drives or brakes).

``--weave-settings`` asks what the friction law's settings trade on the CommonRoad weave
(accelerating at 1.2-1.5 m/s^2 throughout): the SMO's vy with the driving gate moved, the
law's memory, filter and excitation changed one at a time, and the vehicle file's tyres
without their combined slip, with the
share of the weave it adapts and the scale it uses there (mean, 5th-95th percentile, over t >= 2
s), beside `mu-step` (vy and the time back within 0.05 m/s after the step) and braking in a turn.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from vestim.estimators import estimators
from vestim.metrics import rmse
from vestim.physics.adaptation import DEFAULT_FRICTION
from vestim.physics.params import default_vehicle, load_vehicle_file
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp

ROOT = Path(__file__).resolve().parents[1]
T_FROM = 2.0
WHEELS = ("fl", "fr", "rl", "rr")


def scenario_case(name: str, sensors=None):
    scenario = SCENARIOS[name]
    columns = simulate(scenario, dt=1e-4, observer=False)
    sensed = columns if sensors is None else sensors.apply(columns)
    rows = scenario_rows(sensed, scenario.observer_friction, scenario.observer_told_friction)
    return scenario.observer_vehicle(default_vehicle()), columns, rows


def straight_case():
    from vestim.simulation.scenarios import Scenario, _table

    straight = Scenario(name="straight", summary="60 s straight at 100 km/h", duration=60.0, inputs=lambda t: _table(t), truth_initial=(27.78, 0.0, 0.0))
    columns = simulate(straight, dt=1e-3, observer=False)
    return default_vehicle(), columns, scenario_rows(esp(seed=1).apply(columns))


def errors(result, columns) -> dict:
    late = columns["t"] >= T_FROM
    truth_mu = np.column_stack([columns[f"mu_{wheel}"] for wheel in WHEELS]).max(axis=1)
    used = result.mu.max(axis=1)
    at_4 = np.searchsorted(columns["t"], 4.0)
    wrong = np.flatnonzero((columns["t"] >= 6.0) & (np.abs(result.vy - columns["vy"]) > 0.05))
    return {
        "vx": rmse((result.vx - columns["vx"])[late]),
        "vy": rmse((result.vy - columns["vy"])[late]),
        "mu_error_at_4s": float(abs(used[at_4] - truth_mu[at_4])),
        "mu_moves": float(np.ptp(used)),
        "recovery_after_6s": float(columns["t"][wrong[-1]] - 6.0) if wrong.size else 0.0,
    }


def commonroad_cases():
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import commonroad_drives
    except ImportError:
        return {}
    from vestim.io.logs import Log
    from vestim.pipeline.rows import measurement_rows

    vehicle = load_vehicle_file(ROOT / "examples" / "vehicles" / "commonroad_vehicle2.toml").vehicle
    cases = {}
    for name, make in commonroad_drives.DRIVES.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            frame = make()
        log = Log.from_pandas(frame)
        rows, _ = measurement_rows(log.columns, name, nominal_mu=vehicle.nominal_mu)
        columns = dict(log.columns)
        columns.update({f"mu_{wheel}": np.full(rows.shape[0], vehicle.nominal_mu) for wheel in WHEELS})  # no truth friction: the nominal
        cases[f"CommonRoad {name}"] = (vehicle, columns, rows)
    return cases


#: The friction scales per axle ``--commonroad-scales`` tries.
SCALES = (0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.35, 1.5)


def commonroad_scales() -> None:
    """The vy RMSE of each estimator on the CommonRoad drives with constant friction scales per axle (see the module's docstring)."""
    from vestim.layout import M_MU

    cases = commonroad_cases()
    if not cases:
        raise SystemExit("the CommonRoad drives need commonroad-vehicle-models (pip install '.[test]')")
    print("| estimator | front, rear scale | " + " | ".join(f"{name} vy [m/s]" for name in cases) + " |")
    print("|---|---|" + "---|" * len(cases))
    for estimator in estimators("estimator"):
        table = {}
        for front in SCALES:
            for rear in SCALES:
                row = []
                for vehicle, columns, rows in cases.values():
                    told = rows.copy()
                    told[:, M_MU : M_MU + 2] *= front
                    told[:, M_MU + 2 : M_MU + 4] *= rear
                    row.append(errors(estimator.run(vehicle, columns["t"], told), columns)["vy"])
                table[(front, rear)] = row
        single = min((key for key in table if key[0] == key[1]), key=lambda key: max(table[key]))
        pair = min(table, key=lambda key: max(table[key]))
        online = []
        for vehicle, columns, rows in cases.values():
            result = estimator.run(vehicle, columns["t"], rows, None, None, DEFAULT_FRICTION)
            online.append(float(np.mean(result.mu.max(axis=1)[columns["t"] >= T_FROM]) / vehicle.nominal_mu))
        for label, key in (("1, 1 (told right)", (1.0, 1.0)), (f"{single[0]:g}, {single[1]:g} (best single)", single), (f"{pair[0]:g}, {pair[1]:g} (best pair)", pair)):
            print(f"| {estimator.name} | {label} | " + " | ".join(f"{value:.4f}" for value in table[key]) + " |")
        print(f"| {estimator.name} | the online estimate's mean scale | " + " | ".join(f"{value:.3f}" for value in online) + " |", flush=True)
    balances = [balance_scales(vehicle, columns) for vehicle, columns, _ in cases.values()]
    print("| (the truth) | the scale from m a_y = theta F_y, at the true state | " + " | ".join(f"{balance['lateral']:.3f}" for balance in balances) + " |")
    print("| (the truth) | the scale from I_z dr/dt = theta M_z, at the true state | " + " | ".join(f"{balance['yaw']:.3f}" for balance in balances) + " |")
    print("| (the truth) | the same over 1 s windows, lowest-highest | " + " | ".join("{:.3f}-{:.3f}".format(*balance["yaw_windows"]) for balance in balances) + " |")
    print(
        "| (the truth) | the scale from m a_x = theta F_x, at the true state, where a_x is 0.5 m/s^2 or more either way | "
        + " | ".join("-" if np.isnan(balance["longitudinal"]) else f"{balance['longitudinal']:.3f}" for balance in balances)
        + " |"
    )


#: Shortest run of samples [s] a balance is fitted over (a window, or the samples where the car drives or brakes).
BALANCE_WINDOW = 1.0
#: |a_x| [m/s^2] from which the longitudinal-force balance is fitted (below it the forces are the rolling car's, near zero).
LONGITUDINAL_BALANCE_FROM = 0.5


def balance_scales(vehicle, columns) -> dict:
    """The friction scales that fit each balance with the model at the true state (least squares over t >= 2 s).

    ``lateral``: ``m a_y = theta F_y``; ``yaw``: ``I_z dr/dt = theta M_z``, and ``yaw_windows`` its
    lowest and highest over windows of :data:`BALANCE_WINDOW` (half overlapping); ``longitudinal``:
    ``m a_x = theta F_x`` where ``|a_x| >=`` :data:`LONGITUDINAL_BALANCE_FROM` (NaN if that is shorter
    than a window).
    """
    from vestim.physics import model

    parameters, unit = model.kernel_parameters(vehicle), model.unit_scratch()
    mu = np.full(len(WHEELS), vehicle.nominal_mu)
    late = np.flatnonzero(columns["t"] >= T_FROM)
    forces = np.empty((late.size, 3))
    for index, k in enumerate(late):
        omega = np.array([columns[f"omega_{wheel}"][k] for wheel in WHEELS])
        model.unit_forces(parameters.vehicle, parameters.tyre, columns["vx"][k], columns["vy"][k], columns["yaw_rate"][k], omega, columns["steer"][k], mu, unit)
        forces[index] = model.resultant_forces(parameters.vehicle, unit, columns["ax"][k], columns["ay"][k])
    measured = np.column_stack([
        vehicle.mass * columns["ax"][late], vehicle.mass * columns["ay"][late], vehicle.yaw_inertia * np.gradient(columns["yaw_rate"], columns["t"])[late],
    ])  # fmt: skip

    def fit(rows, column):
        return float(measured[rows, column] @ forces[rows, column] / (forces[rows, column] @ forces[rows, column]))

    window = int(round(BALANCE_WINDOW / np.median(np.diff(columns["t"]))))
    windows = [fit(slice(start, start + window), 2) for start in range(0, late.size - window + 1, window // 2)]
    driving = np.flatnonzero(np.abs(columns["ax"][late]) >= LONGITUDINAL_BALANCE_FROM)
    return {
        "lateral": fit(slice(None), 1),
        "yaw": fit(slice(None), 2),
        "yaw_windows": (min(windows), max(windows)),
        "longitudinal": fit(driving, 0) if driving.size >= window else float("nan"),
    }


#: The friction law's settings ``--weave-settings`` tries, each beside the defaults; ``PURE_SLIP``
#: runs the CommonRoad drives with the vehicle file's tyres without their combined slip.
PURE_SLIP = "pure_slip"
WEAVE_SETTINGS = (
    {},
    {"combined_driving_gate": 1.0},
    {"combined_driving_gate": 1.5},
    {"combined_driving_gate": 3.0},
    {"forgetting_time": 0.5},
    {"filter_time": 0.2},
    {"excitation": 600.0},
    {"excitation": 150.0},
    {PURE_SLIP: True},
    {PURE_SLIP: True, "driving_gate": 2.0},
)


def weave_settings() -> None:
    """The SMO on the CommonRoad weave, `mu-step` and braking in a turn with the settings of :data:`WEAVE_SETTINGS` (see the module's docstring)."""
    cases = commonroad_cases()
    if not cases:
        raise SystemExit("the CommonRoad drives need commonroad-vehicle-models (pip install '.[test]')")
    chosen = {name: cases[f"CommonRoad {name}"] for name in ("weave-accelerating", "braking-in-a-turn")}
    chosen["mu-step"] = scenario_case("mu-step")
    smo = next(estimator for estimator in estimators("estimator") if estimator.name == "smo")
    print("| settings changed | weave vy [m/s] | weave: adapting, scale mean (5-95%) | braking in a turn vy [m/s] | mu-step vy [m/s], back after [s] |")
    print("|---|---|---|---|---|")
    for changes in WEAVE_SETTINGS:
        settings = {key: value for key, value in changes.items() if key != PURE_SLIP}
        found, results = {}, {}
        for name, (vehicle, columns, rows) in chosen.items():
            if changes.get(PURE_SLIP) and name != "mu-step":
                vehicle = vehicle.replace(combined_slip=None)
            results[name] = smo.run(vehicle, columns["t"], rows, None, None, DEFAULT_FRICTION.replace(**settings))
            found[name] = errors(results[name], columns)
        vehicle, columns, _ = chosen["weave-accelerating"]
        late = columns["t"] >= T_FROM
        scale = results["weave-accelerating"].mu.max(axis=1)[late] / vehicle.nominal_mu
        adapting = np.mean(np.asarray(results["weave-accelerating"].friction)[late] == "adapting")
        low, high = np.quantile(scale, [0.05, 0.95])
        label = ", ".join("pure-slip tyres" if key == PURE_SLIP else f"{key} {value:g}" for key, value in changes.items()) or "none (the defaults)"
        weave, step = found["weave-accelerating"], found["mu-step"]
        print(
            f"| {label} | {weave['vy']:.4f} | {adapting:.0%}, {scale.mean():.3f} ({low:.3f}-{high:.3f}) | "
            f"{found['braking-in-a-turn']['vy']:.4f} | {step['vy']:.4f}, {step['recovery_after_6s']:.2f} |",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    choice = parser.add_mutually_exclusive_group()
    choice.add_argument("--commonroad-scales", action="store_true", help="the CommonRoad drives with constant friction scales per axle instead")
    choice.add_argument("--weave-settings", action="store_true", help="what the friction law's settings trade on the CommonRoad weave instead")
    arguments = parser.parse_args()
    if arguments.commonroad_scales:
        commonroad_scales()
        return
    if arguments.weave_settings:
        weave_settings()
        return
    cases = {
        "paper-mu": scenario_case("paper-mu"),
        "mu-step": scenario_case("mu-step"),
        "wet": scenario_case("wet"),
        "paper": scenario_case("paper"),
        "straight 60 s, ESP noise": straight_case(),
        "paper-mu --sensors esp": scenario_case("paper-mu", esp(seed=1)),
        **commonroad_cases(),
    }
    print("| case | estimator | known vx / vy [m/s] | estimate vx / vy [m/s] | estimate: |mu error| at 4 s, mu moves, vy back after step [s] |")
    print("|---|---|---|---|---|")
    for case, (vehicle, columns, rows) in cases.items():
        for estimator in estimators("estimator"):
            known = errors(estimator.run(vehicle, columns["t"], rows), columns)
            estimated = errors(estimator.run(vehicle, columns["t"], rows, None, None, DEFAULT_FRICTION), columns)
            print(
                f"| {case} | {estimator.name} | {known['vx']:.4f} / {known['vy']:.4f} | {estimated['vx']:.4f} / {estimated['vy']:.4f} | "
                f"{estimated['mu_error_at_4s']:.3f}, {estimated['mu_moves']:.3f}, {estimated['recovery_after_6s']:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
