"""The core issue's acceptance: the three paper scenarios at the default settings, via the CLI.

Errors and consistency are computed here from ``timeseries.csv``, independently of
``metrics.json``.  About a minute in all (3 x 3 million plant steps at 5 us).
"""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

LIMITS = {
    "paper": {"vx": 0.05, "vy": 0.05, "yaw_rate": 0.01},
    "paper-params": {"vx": 0.1, "vy": 0.1},
    "paper-mu": {"vx": 0.5, "vy": 0.5},
}


@pytest.fixture(scope="module", params=list(LIMITS))
def run(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    result = subprocess.run([sys.executable, "-m", "vestim", "run", request.param, "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return request.param, pd.read_csv(out / "timeseries.csv"), json.loads((out / "metrics.json").read_text())


def test_errors_within_limits(run):
    name, frame, metrics = run
    late = frame[frame["t"] >= 2.0]
    for state, limit in LIMITS[name].items():
        rmse = float(np.sqrt(np.mean((late[f"{state}_hat"] - late[state]) ** 2)))
        assert rmse <= limit, (name, state, rmse)
        assert rmse == pytest.approx(metrics["rmse"][state], rel=1e-6, abs=1e-9)


def test_rows_every_millisecond_or_finer(run):
    _, frame, _ = run
    assert np.diff(frame["t"]).max() <= 1e-3 + 1e-12
    assert frame["t"].iloc[-1] == pytest.approx(15.0)


def test_truth_is_physically_consistent(run):
    _, frame, _ = run
    t = frame["t"].to_numpy()
    vx, vy, r = (frame[k].to_numpy() for k in ("vx", "vy", "yaw_rate"))
    dvx, dvy = np.gradient(vx, t), np.gradient(vy, t)
    residual_x = frame["ax"].to_numpy() - (dvx - vy * r)
    residual_y = frame["ay"].to_numpy() - (dvy + vx * r)
    assert np.sqrt(np.mean(residual_x**2)) < 0.02 * np.abs(frame["ax"]).max()
    assert np.sqrt(np.mean(residual_y**2)) < 0.02 * np.abs(frame["ay"]).max()


def test_scenario_contains_what_the_paper_describes(run):
    _, frame, _ = run
    t = frame["t"].to_numpy()

    def during(a, b, column):
        return frame[column].to_numpy()[(t >= a) & (t < b)]

    # two lane changes: steer to the left then to the right, twice
    for start, end in ((0.5, 2.5), (8.0, 11.0)):
        steer = during(start, end, "steer")
        assert steer.max() > np.deg2rad(1.0) and steer.min() < -np.deg2rad(1.0)
    assert np.abs(during(3.0, 7.9, "steer")).max() == 0.0
    # braking then accelerating torques in [4, 6] s
    for wheel in ("fl", "fr", "rl", "rr"):
        assert during(4.2, 4.8, f"torque_{wheel}").max() < -300.0
    for wheel in ("fl", "fr"):
        assert during(5.2, 5.8, f"torque_{wheel}").min() > 400.0
    assert during(4.2, 4.8, "ax").max() < -3.0 and during(5.2, 5.8, "ax").min() > 1.0
    # braking on the mu-split to the end
    assert during(7.0, 15.0, "ax").max() < -0.5
    # the mu step at 6 s on the right wheels only
    for wheel in ("fr", "rr"):
        assert np.all(during(0.0, 6.0, f"mu_{wheel}") == 1.0) and np.all(during(6.001, 15.1, f"mu_{wheel}") == 0.5)
    for wheel in ("fl", "rl"):
        assert np.all(frame[f"mu_{wheel}"] == 1.0)
    # physically sane: vx above 10 m/s, no locked or spinning wheel, no spin-out
    assert frame["vx"].min() > 10.0
    radius = 0.31
    for wheel in ("fl", "fr", "rl", "rr"):
        slip = frame[f"omega_{wheel}"] * radius / frame["vx"] - 1.0
        assert np.abs(slip).max() < 0.12
    assert np.degrees(np.abs(np.arctan2(frame["vy"], frame["vx"])).max()) < 6.0
