"""The real-log targets (docs/real-data.md): the Stanford protocol before and after tuning, and the sensor offsets on `paper`.

Run:

    python benchmarks/real_data_targets.py [--dataset ../shared/datasets/stanford-20140222]

Stanford (skipped, saying so, where the dataset is absent): `vestim validate` with the raw and the
filtered signals, the friction known, and the raw signals with the friction estimated (this
log's default): sideslip RMSE [deg] on t >= 300 s of the fitted file's settings (the
noise-aware defaults) and of the tuned ones, beside the linear single-track KF.  Offsets:
`paper` through a sensor file with an ay bias and a steering offset, every estimator from the
first sample, with and without ``--offsets estimate``: vy RMSE over t >= 2 s and the offsets
at t = 10 s; then the same with ESP noise on top for six seeds.  About three minutes.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vestim.analysis.validation import validate
from vestim.estimators import estimators
from vestim.estimators.base import default_initial
from vestim.io.columns import load_column_map
from vestim.metrics import rmse
from vestim.physics.offsets import DEFAULT_OFFSETS, OFFSET_CHANNELS
from vestim.physics.params import default_vehicle, load_vehicle_file
from vestim.pipeline.sources import load_log
from vestim.pipeline.steps import estimate_scenario, scenario_rows, sense, simulate
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import ESP_NOISE, SensorModel

ROOT = Path(__file__).resolve().parents[1]
DATASET = ROOT.parent / "shared" / "datasets" / "stanford-20140222"
SPLIT = 300.0
#: The issue's case: an ay bias [m/s^2] and a steering offset [rad].
BIAS = {"ay": 0.3, "steer": 0.02}
#: Seeds of the ESP noise on top of that bias (the spread of what the offsets learn).
NOISE_SEEDS = range(6)


def stanford(dataset: Path) -> None:
    if not dataset.is_dir():
        print(f"Stanford: {dataset} not present, skipped")
        return
    base = load_vehicle_file(ROOT / "examples/vehicles/stanford_base.toml")
    print("| signals | friction | settings | smo | ekf | ukf | linear_kf | tuning [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for signals, friction in (("filtered", "known"), ("raw", "known"), ("raw", "estimate")):
        columns = ROOT / "examples/columns" / ("stanford_filtered.toml" if signals == "filtered" else "stanford.toml")
        log = load_log(dataset, load_column_map(columns), base.vehicle, base.imu)
        result = validate(log, base, SPLIT, friction=friction)
        table = {(row["estimator"], row["settings"]): row["rmse_beta_deg"] for row in result.rows}
        baseline = table[("linear_kf", "fit part")]
        for settings in ("fitted file", "tuned"):
            cells = [f"{table[(name, settings)]:.3f}" for name in ("smo", "ekf", "ukf")]
            tuning = f"{result.tuning.seconds:.1f}" if settings == "tuned" else ""
            print(f"| {signals} | {friction} | {settings} | {' | '.join(cells)} | {baseline:.3f} | {tuning} |")


def offsets() -> None:
    vehicle, scenario = default_vehicle(), SCENARIOS["paper"]
    columns = simulate(scenario, vehicle, dt=1e-4)
    sensors = SensorModel(bias=BIAS)
    first = default_initial(scenario_rows(sense(columns, sensors), 1.0)[:1], vehicle.wheel_radius)
    late, ten = columns["t"] >= 2.0, np.searchsorted(columns["t"], 10.0)
    print(f"\npaper, sensor bias {BIAS}: vy RMSE [m/s] over t >= 2 s; offsets at t = 10 s ({', '.join(OFFSET_CHANNELS)})")
    print("| estimator | offsets off | --offsets estimate | offsets at 10 s |")
    print("|---|---|---|---|")
    for estimator in estimators("estimator"):
        vy = {}
        for label, tracking in (("off", None), ("estimate", DEFAULT_OFFSETS)):
            result, _ = estimate_scenario(estimator, scenario, vehicle, columns, sensors, initial=first, offsets=tracking)
            vy[label] = rmse((result.vy - columns["vy"])[late])
            learnt = result.offsets
        at_ten = learnt[ten]
        print(f"| {estimator.name} | {vy['off']:.4f} | {vy['estimate']:.4f} | {', '.join(f'{value:.4g}' for value in at_ten)} |")
    print(f"\nthe same with ESP noise on top, seeds {NOISE_SEEDS.start}-{NOISE_SEEDS.stop - 1}: vy RMSE with --offsets estimate; ay bias and steering offset at t = 10 s")
    print("| seed | smo | ekf | ukf | ay, steer at 10 s |")
    print("|---|---|---|---|---|")
    for seed in NOISE_SEEDS:
        noisy = SensorModel(noise=dict(ESP_NOISE), bias=BIAS, seed=seed)
        start = default_initial(scenario_rows(sense(columns, noisy), 1.0)[:1], vehicle.wheel_radius)
        cells = []
        for estimator in estimators("estimator"):
            result, _ = estimate_scenario(estimator, scenario, vehicle, columns, noisy, initial=start, offsets=DEFAULT_OFFSETS)
            cells.append(f"{rmse((result.vy - columns['vy'])[late]):.4f}")
        at_ten = result.offsets[ten]
        print(f"| {seed} | {' | '.join(cells)} | {at_ten[OFFSET_CHANNELS.index('ay')]:.3f}, {at_ten[OFFSET_CHANNELS.index('steer')]:.4f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, default=DATASET, help="the Stanford dataset's folder")
    arguments = parser.parse_args()
    started = time.perf_counter()
    stanford(arguments.dataset)
    offsets()
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
