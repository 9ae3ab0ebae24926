"""`vestim compare`: every estimator on the same data; the baselines' acceptance on noisy `paper`."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from vestim.analysis.compare import TABLE_COLUMNS, run_comparison, scenario_data
from vestim.physics.params import default_vehicle
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    out = tmp_path_factory.mktemp("noisy")
    result = subprocess.run([sys.executable, "-m", "vestim", "compare", "paper", "--sensors", "esp", "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return out, pd.read_csv(out / "comparison.csv").set_index("estimator")


def test_writes_the_files(noisy):
    out, table = noisy
    assert {"comparison.csv", "comparison.md", "estimates.png", "errors.png"} <= {p.name for p in out.iterdir()}
    assert list(table.reset_index().columns) == list(TABLE_COLUMNS)
    assert list(table.index) == ["smo", "smo+mu", "ekf", "ekf+mu", "ukf", "ukf+mu", "wheel_speed_vx", "zero_vy", "open_loop"]
    assert list(table["friction"].fillna("")) == ["known", "estimate"] * 3 + [""] * 3
    assert "| `smo` | known |" in (out / "comparison.md").read_text()
    estimates = pd.read_parquet(out / "estimates.parquet")
    assert {"smo+mu.mu_hat_fl", "smo+mu.friction_status", "ukf.mu_hat_rr"} <= set(estimates.columns)
    assert "wheel_speed_vx.mu_hat_fl" not in estimates.columns


def test_noisy_paper_acceptance(noisy):
    _, table = noisy
    best_vy = table.loc[["smo", "ekf", "ukf"], "rmse_vy"].min()
    assert best_vy <= table.loc["zero_vy", "rmse_vy"] / 5
    for name in ("ekf", "ukf"):
        assert table.loc[name, "rmse_vx"] <= 0.3 and table.loc[name, "rmse_vy"] <= 0.3
    for name in ("smo", "ekf", "ukf"):  # the friction right and estimated: not spoiled by the noise
        assert table.loc[f"{name}+mu", "rmse_vy"] <= table.loc[name, "rmse_vy"] + 2e-3, name
    assert np.isnan(table.loc["zero_vy", "rmse_vx"]) and np.isnan(table.loc["wheel_speed_vx", "rmse_vy"])
    assert (table["ns_per_sample"] > 0).all()


def test_every_estimator_converges_on_paper():
    comparison = run_comparison(scenario_data(SCENARIOS["paper"], default_vehicle(), SCENARIOS["paper"].gains, dt=1e-4))
    rows = {row["estimator"]: row for row in comparison.rows}
    for name in ("smo", "ekf", "ukf"):
        assert rows[name]["rmse_vx"] < 0.05 and rows[name]["rmse_vy"] < 0.05, name
        assert rows[name]["convergence_time_vx"] < 2.0


def test_from_the_paper_initial_error_smo_and_ukf_converge():
    """The paper's -20% vx start is beyond the tyre peak: the EKF's linearisation points the wrong way there."""
    data = scenario_data(SCENARIOS["paper"], default_vehicle(), SCENARIOS["paper"].gains, dt=1e-4, initial="scenario")
    rows = {row["estimator"]: row for row in run_comparison(data).rows}
    assert rows["smo"]["rmse_vx"] < 0.01 and rows["ukf"]["rmse_vx"] < 0.05
    assert rows["open_loop"]["rmse_vx"] > 5.0  # it keeps its initial error for ever


def test_bad_sources_are_one_line_errors(tmp_path):
    for args, fragment in ((("nowhere",), "is not a scenario"), (("paper", "--sensors", str(tmp_path / "none.toml")), "sensor file not found")):
        result = subprocess.run([sys.executable, "-m", "vestim", "compare", *args, "--out", str(tmp_path / "o")], capture_output=True, text=True)
        assert result.returncode == 2 and "Traceback" not in result.stderr and fragment in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_esp_noise_is_seeded_and_at_the_stated_levels():
    columns = {"t": np.zeros(100000), "ax": np.zeros(100000), "yaw_rate": np.zeros(100000)}
    first, second = esp().apply(columns), esp().apply(columns)
    assert np.array_equal(first["ax"], second["ax"])
    assert np.std(first["ax"]) == pytest.approx(0.1, rel=0.02)
    assert np.std(first["yaw_rate"]) == pytest.approx(0.005, rel=0.02)


def test_a_log_gets_the_sensors_noise_then_the_prefilter():
    from vestim.analysis.compare import log_data
    from vestim.io.logs import Log
    from vestim.layout import M_AY
    from vestim.physics.prefilter import Prefilter
    from vestim.pipeline.sources import prefiltered_log
    from vestim.simulation.loop import run_scenario

    columns = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    log = Log(columns={name: columns[name] for name in ("t", "ax", "ay", "yaw_rate", "steer", "vx", "vy", "omega_fl", "omega_fr", "omega_rl", "omega_rr")}, source="sim")
    prefilter = Prefilter(10.0)
    data = log_data(log, default_vehicle(), sensors=esp(seed=1), prefilter=prefilter)
    clean = prefiltered_log(log, prefilter).columns["ay"]
    behind = np.std(data.measurements[1000:, M_AY] - clean[1000:])
    assert behind == pytest.approx(0.1 * prefilter.noise_gain(1000.0), rel=0.1)  # ESP-like ay noise, filtered after it is added, not before
    assert np.array_equal(data.truth["vy"], log.columns["vy"])  # the reference as read
    assert not np.isfinite(data.truth["yaw_rate"]).any()  # a log's yaw rate is an input, never scored as a reference
