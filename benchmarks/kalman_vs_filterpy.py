"""vestim's UKF against filterpy's UnscentedKalmanFilter on the same model, tuning and log: time per sample.

filterpy's filter gets vestim's compiled process and measurement functions as its ``fx`` and
``hx`` (as in tests/estimators/test_ukf.py, which shows that the two filters give the same
estimates); what is timed is a whole 1 kHz log of the `paper` scenario with ESP-like noise.
Run (filterpy is a test dependency):

    python benchmarks/kalman_vs_filterpy.py [--samples N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vestim.estimators import run_ekf, run_ukf
from vestim.estimators.process import measure, measured, transition
from vestim.physics.kalman_tuning import DEFAULT_TUNING
from vestim.layout import ESTIMATE_SIZE, FILTER_MEASUREMENT_SIZE
from vestim.physics.model import kernel_parameters, unit_scratch
from vestim.physics.params import default_vehicle
from vestim.pipeline.steps import scenario_rows
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp


def filterpy_ukf(vehicle, times, rows, tuning, initial) -> np.ndarray:
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    params, unit = kernel_parameters(vehicle), unit_scratch()

    def fx(x, dt, previous):
        return transition(params.vehicle, params.tyre, np.ascontiguousarray(x), previous, dt, unit)

    def hx(x, current):
        return measure(params.vehicle, params.tyre, np.ascontiguousarray(x), current, unit)

    points = MerweScaledSigmaPoints(ESTIMATE_SIZE, alpha=tuning.alpha, beta=tuning.beta, kappa=tuning.kappa)
    ukf = UnscentedKalmanFilter(dim_x=ESTIMATE_SIZE, dim_z=FILTER_MEASUREMENT_SIZE, dt=1e-3, hx=hx, fx=fx, points=points)
    ukf.x, ukf.P, ukf.R = initial.copy(), tuning.initial_covariance(), tuning.measurement_covariance()
    out = np.empty((times.size, ESTIMATE_SIZE))
    for k in range(times.size):
        dt = times[k] - times[k - 1] if k else 0.0
        ukf.Q = tuning.process_density() * dt
        ukf.predict(dt=dt, previous=rows[k - 1] if k else rows[0])
        ukf.update(measured(params.vehicle, rows[k]), current=rows[k])
        out[k] = ukf.x
    return out


def best_of(function, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=3000, help="samples of the log filterpy runs (it is slow) [default: 3000]")
    args = parser.parse_args()
    vehicle = default_vehicle()
    columns = esp().apply(run_scenario(SCENARIOS["paper"], dt=1e-4).columns)
    times, rows = columns["t"], scenario_rows(columns)
    initial = np.array([25.0, 0.3, 0.1])
    short_t, short_rows = times[: args.samples], rows[: args.samples]
    run_ukf(vehicle, short_t[:50], short_rows[:50], DEFAULT_TUNING, initial)  # load the compiled code
    run_ekf(vehicle, short_t[:50], short_rows[:50], DEFAULT_TUNING, initial)
    filterpy_ukf(vehicle, short_t[:20], short_rows[:20], DEFAULT_TUNING, initial)
    reference = best_of(lambda: filterpy_ukf(vehicle, short_t, short_rows, DEFAULT_TUNING, initial), 2) / short_t.size
    ours_ukf = best_of(lambda: run_ukf(vehicle, times, rows, DEFAULT_TUNING, initial), 5) / times.size
    ours_ekf = best_of(lambda: run_ekf(vehicle, times, rows, DEFAULT_TUNING, initial), 5) / times.size
    ours = run_ukf(vehicle, short_t, short_rows, DEFAULT_TUNING, initial)
    theirs = filterpy_ukf(vehicle, short_t, short_rows, DEFAULT_TUNING, initial)
    difference = np.abs(np.stack([ours.vx, ours.vy, ours.yaw_rate], axis=1) - theirs).max()
    print(f"filterpy UKF: {1e6 * reference:.1f} us/sample ({short_t.size} samples)")
    print(f"vestim UKF:   {1e6 * ours_ukf:.2f} us/sample ({times.size} samples): {reference / ours_ukf:.0f}x filterpy; largest difference {difference:.1e}")
    print(f"vestim EKF:   {1e6 * ours_ekf:.2f} us/sample: {reference / ours_ekf:.0f}x filterpy's UKF")


if __name__ == "__main__":
    main()
