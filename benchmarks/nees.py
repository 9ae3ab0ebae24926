"""Is the EKF's and the UKF's covariance honest?  NEES over a seeded Monte Carlo sweep (docs/uncertainty.md).

Run:

    python benchmarks/nees.py [--runs 200] [--every 10] [--sensor-noise]

The `paper` drive is simulated once (its truth: vx, vy, yaw rate); each run draws ESP-grade
sensor noise with its own seed and runs the filter sample by sample (the streaming class, whose
covariance is the batch filter's).  At every ``--every``-th sample after 2 s the normalised
estimation error squared ``e' P^-1 e`` (``e``: estimate minus truth of vx, vy, yaw rate) is
averaged over the runs (ANEES).  With ``N`` runs an honest filter's ANEES lies in the two-sided
95% band ``[chi2_0.025(3N), chi2_0.975(3N)] / N`` (Bar-Shalom, Li and Kirubarajan, "Estimation
with Applications to Tracking and Navigation", section 5.4); the table gives its mean over time
and the share of the times inside the band.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import chi2

from vestim.estimators import get
from vestim.estimators.base import Sample
from vestim.layout import ESTIMATE_SIZE, MEASUREMENT_FIELDS
from vestim.physics.kalman_tuning import DEFAULT_TUNING, KalmanTuning
from vestim.physics.params import default_vehicle
from vestim.physics.sensor_noise import ESP_SENSOR_NOISE
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import ESP_NOISE, SensorModel

#: Scored from this time on [s] (the start-up left out, as everywhere).
T_FROM = 2.0


def anees(name: str, runs: int, every: int, tuning: KalmanTuning = DEFAULT_TUNING) -> tuple[np.ndarray, np.ndarray, float]:
    """The ANEES of filter ``name`` with ``tuning`` at the scored samples, their times, and the filter's vy RMSE [m/s] over the runs."""
    columns = run_scenario(SCENARIOS["paper"], dt=1e-4, observer=False).columns
    times = columns["t"]
    truth = np.column_stack([columns["vx"], columns["vy"], columns["yaw_rate"]])
    scored = np.flatnonzero(times >= T_FROM)[::every]
    total, squared = np.zeros(scored.size), 0.0
    estimator, vehicle = get(name, "estimator"), default_vehicle()
    for seed in range(runs):
        sensed = SensorModel(noise=dict(ESP_NOISE), seed=seed).apply(columns)
        rows = np.column_stack([sensed[field] for field in MEASUREMENT_FIELDS])
        streaming = estimator.streaming(vehicle, tuning)
        position = 0
        for k in range(times.size):
            state = streaming.step(Sample(times[k], *rows[k]))
            if position < scored.size and k == scored[position]:
                error = np.array([state.vx, state.vy, state.yaw_rate]) - truth[k]
                total[position] += float(error @ np.linalg.solve(streaming.covariance, error))
                squared += error[1] ** 2
                position += 1
    return total / runs, times[scored], float(np.sqrt(squared / (runs * scored.size)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--every", type=int, default=10, help="score every EVERY-th sample (1 kHz)")
    parser.add_argument("--sensor-noise", action="store_true",
                        help="also with [filter]'s ax, ay and yaw-rate noise set to the sensors' own (ESP-grade); the wheel speed's allowance (slip) kept")
    args = parser.parse_args()
    low, high = chi2.ppf(0.025, ESTIMATE_SIZE * args.runs) / args.runs, chi2.ppf(0.975, ESTIMATE_SIZE * args.runs) / args.runs
    print(f"`paper`, ESP noise, {args.runs} seeded runs: the 95% band of the ANEES is [{low:.3f}, {high:.3f}] (3 states)\n")
    tunings = {"defaults": DEFAULT_TUNING}
    if args.sensor_noise:
        noise = ESP_SENSOR_NOISE
        tunings["ax, ay, yaw rate: the sensors'"] = DEFAULT_TUNING.replace(measurement=(noise.ax, noise.ay, noise.yaw_rate, DEFAULT_TUNING.measurement[3]))
    print("| filter | [filter] measurement noise | ANEES, mean over time | median | inside the band | vy RMSE [m/s] |")
    print("|---|---|---|---|---|---|")
    for label, tuning in tunings.items():
        for name in ("ekf", "ukf"):
            values, _, vy_rmse = anees(name, args.runs, args.every, tuning)
            inside = np.mean((values >= low) & (values <= high))
            print(f"| {name} | {label} | {values.mean():.3f} | {np.median(values):.3f} | {100 * inside:.0f}% of the times | {vy_rmse:.4f} |")


if __name__ == "__main__":
    main()
