"""The command line, through a subprocess as a user runs it."""

import json
import subprocess
import sys

import pytest

from vestim.physics.params import load_vehicle_file


def vestim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("command", [[], ["run"], ["scenarios"], ["vehicle"], ["estimate"], ["compare"], ["stability"], ["sweep"], ["bench"], ["fit-tyre"], ["validate"], ["tune"], ["reliability"], ["report"]])
def test_every_help_shows_an_example(command):
    result = vestim(*command, "--help")
    assert result.returncode == 0
    assert "Example" in result.stdout


def test_scenarios_one_line_each():
    result = vestim("scenarios")
    assert result.returncode == 0
    lines = result.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines][:3] == ["paper", "paper-params", "paper-mu"]


def test_vehicle_prints_a_valid_file(tmp_path):
    result = vestim("vehicle")
    assert result.returncode == 0
    path = tmp_path / "car.toml"
    path.write_text(result.stdout)
    assert load_vehicle_file(path).vehicle.mass == 1500.0


def test_run_writes_the_files(tmp_path):
    out = tmp_path / "out"
    result = vestim("run", "paper", "--dt", "1e-4", "--out", str(out))
    assert result.returncode == 0, result.stderr
    names = {p.name for p in out.iterdir()}
    assert {"timeseries.csv", "metrics.json", "steering.png", "torques.png", "friction.png", "accelerations.png", "estimates.png"} <= names
    assert not [n for n in names if n.startswith(".")]  # no temporary file left
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["t_from"] == 2.0
    assert set(metrics["rmse"]) == {"vx", "vy", "yaw_rate"}
    assert "paper: RMSE" in result.stdout


def test_run_no_plots(tmp_path):
    result = vestim("run", "paper-mu", "--dt", "1e-4", "--observer-rate", "1000", "--no-plots", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert not list(tmp_path.glob("*.png"))


def _assert_clean_failure(result, fragment, out_dir):
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert fragment in lines[0]
    assert not out_dir.exists()


def test_bad_vehicle_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(vestim("vehicle").stdout.replace("mu_slide = 0.8", "mu_slide = 1.3"))
    out = tmp_path / "out"
    result = vestim("run", "paper", "--vehicle", str(bad), "--out", str(out))
    _assert_clean_failure(result, "mu_slide", out)
    assert str(bad) in result.stderr
    unknown = tmp_path / "unknown.toml"
    unknown.write_text(vestim("vehicle").stdout.replace("[vehicle]\n", "[vehicle]\nspoiler = 1\n"))
    _assert_clean_failure(vestim("run", "paper", "--vehicle", str(unknown), "--out", str(out)), "vehicle.spoiler", out)
    _assert_clean_failure(vestim("run", "paper", "--vehicle", str(tmp_path / "none.toml"), "--out", str(out)), "not found", out)


def test_bad_arguments_are_one_line_and_exit_2(tmp_path):
    out = tmp_path / "out"
    _assert_clean_failure(vestim("run", "nowhere", "--out", str(out)), "unknown scenario", out)
    _assert_clean_failure(vestim("run", "paper", "--dt", "3e-5", "--out", str(out)), "record interval", out)
    result = vestim("run", "paper", "--dt", "fast", "--out", str(out))
    assert result.returncode == 2 and "Traceback" not in result.stderr and not out.exists()


@pytest.mark.parametrize("observer", ["ekf", "ukf"])
def test_run_with_a_kalman_filter(tmp_path, observer):
    result = vestim("run", "paper-mu", "--dt", "1e-4", "--no-plots", "--observer", observer, "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["observer"] == observer
    assert metrics["rmse"]["vy"] < 0.3


def test_run_and_estimate_take_a_sensor_model(tmp_path):
    result = vestim("run", "paper", "--dt", "1e-4", "--no-plots", "--sensors", "esp", "--out", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["sensors"] == "esp"
    assert metrics["rmse"]["vx"] <= 0.3 and metrics["rmse"]["vy"] <= 0.3  # the reliability issue's noisy-paper limits
    import pandas as pd

    frame = pd.read_csv(tmp_path / "run" / "timeseries.csv")
    assert "ax_measured" in frame.columns and frame[["vx_hat", "vy_hat", "yaw_rate_hat"]].notna().all().all()
    faults = tmp_path / "faults.toml"
    faults.write_text("[[dropout]]\nstart = 3.0\nend = 3.5\n")
    result = vestim("estimate", str(tmp_path / "run" / "timeseries.csv"), "--vehicle", str(tmp_path / "car.toml"), "--sensors", str(faults), "--out", str(tmp_path / "e.csv"))
    assert result.returncode == 2 and "vehicle file not found" in result.stderr  # the vehicle is checked first
    (tmp_path / "car.toml").write_text(vestim("vehicle").stdout)
    result = vestim("estimate", str(tmp_path / "run" / "timeseries.csv"), "--vehicle", str(tmp_path / "car.toml"), "--sensors", str(faults), "--out", str(tmp_path / "e.csv"))
    assert result.returncode == 0, result.stderr
    estimate = pd.read_csv(tmp_path / "e.csv")
    assert (estimate["status"] != "ok").sum() == 500 and estimate["vy_hat"].notna().all()


@pytest.mark.parametrize(
    "args, says",
    [
        (["run", "paper", "--observer", "nosuch"], "Invalid value for '--observer'"),
        (["sweep", "paper", "--runs", "0"], "Invalid value for '--runs'"),
        (["run"], "Missing argument 'SCENARIO'"),
        (["estimate", "drive.csv"], "Missing option '--vehicle'"),
        (["run", "paper", "--bogus"], "No such option '--bogus'"),
        (["nosuch"], "No such command 'nosuch'"),
    ],
)
def test_a_bad_option_is_one_line_naming_it(args, says):
    result = vestim(*args)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("vestim: error: ") and says in result.stderr, result.stderr
    assert "--help)" in result.stderr  # and says where to look


def test_vestim_alone_shows_the_help():
    result = vestim()
    assert result.returncode == 2 and "Commands:" in result.stdout + result.stderr


def test_tune_writes_a_vehicle_file_with_observer_and_filter_tables(tmp_path):
    import pandas as pd

    from vestim.physics.params import load_vehicle_file

    result = vestim("run", "paper", "--dt", "1e-4", "--no-plots", "--sensors", "esp", "--out", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    log = tmp_path / "run" / "timeseries.csv"
    (tmp_path / "car.toml").write_text(vestim("vehicle").stdout)
    car, tuned = str(tmp_path / "car.toml"), tmp_path / "tuned.toml"
    result = vestim("tune", str(log), "--vehicle", car, "--until", "9", "--trials", "3", "--out", str(tuned))
    assert result.returncode == 0, result.stderr
    assert "[observer] with smo: score" in result.stdout and "[filter] with ekf: score" in result.stdout
    written = load_vehicle_file(tuned)
    assert written.gains is not None and written.filter is not None and written.vehicle == load_vehicle_file(car).vehicle
    # bad input: one line, exit 2, no file
    _assert_clean_failure(vestim("tune", str(log), "--vehicle", car, "--until", "99", "--out", str(tmp_path / "a.toml")), "--until 99 s must lie inside the log", tmp_path / "a.toml")
    _assert_clean_failure(vestim("tune", str(log), "--vehicle", car, "--out", str(tmp_path / "a.csv")), "written as .toml", tmp_path / "a.csv")
    _assert_clean_failure(vestim("tune", str(log), "--vehicle", car, "--trials", "0", "--out", str(tmp_path / "a.toml")), "Invalid value for '--trials'", tmp_path / "a.toml")
    frame = pd.read_csv(log)
    frame.drop(columns=["vy"]).to_csv(tmp_path / "no_reference.csv", index=False)
    _assert_clean_failure(vestim("tune", str(tmp_path / "no_reference.csv"), "--vehicle", car, "--out", str(tmp_path / "a.toml")), "tuning needs a reference", tmp_path / "a.toml")
    (tmp_path / "bad.toml").write_text(vestim("vehicle").stdout + "\n[sensors]\nay = 40\n")
    _assert_clean_failure(vestim("tune", str(log), "--vehicle", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "a.toml")), "sensors.ay", tmp_path / "a.toml")


def test_offsets_estimate_on_run_and_estimate(tmp_path):
    import pandas as pd

    biased = tmp_path / "biased.toml"
    biased.write_text("seed = 0\n[bias]\nay = 0.3\nsteer = 0.02\n")
    result = vestim("run", "paper", "--dt", "1e-4", "--no-plots", "--sensors", str(biased), "--offsets", "estimate", "--out", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    assert "sensor offsets at the end:" in result.stdout
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    offsets = dict(zip(metrics["offsets"]["channels"], metrics["offsets"]["end"]))
    assert offsets["ay"] == pytest.approx(0.3, rel=0.2) and offsets["steer"] == pytest.approx(0.02, rel=0.2)
    assert metrics["offsets"]["truth"] == [0.0, 0.3, 0.0, 0.02] and metrics["rmse"]["vy"] <= 0.05
    (tmp_path / "car.toml").write_text(vestim("vehicle").stdout)
    out = tmp_path / "e.csv"
    result = vestim("estimate", str(tmp_path / "run" / "timeseries.csv"), "--vehicle", str(tmp_path / "car.toml"), "--offsets", "estimate", "--out", str(out))
    assert result.returncode == 0, result.stderr
    frame = pd.read_csv(out)
    assert {"ax_bias_hat", "ay_bias_hat", "yaw_rate_bias_hat", "steer_offset_hat"} <= set(frame.columns)
    result = vestim("estimate", str(tmp_path / "run" / "timeseries.csv"), "--vehicle", str(tmp_path / "car.toml"), "--out", str(tmp_path / "f.csv"))
    assert "ay_bias_hat" not in pd.read_csv(tmp_path / "f.csv").columns  # off by default
    (tmp_path / "bad.toml").write_text(vestim("vehicle").stdout + "\n[offsets]\nay_bound = -1\n")
    _assert_clean_failure(vestim("estimate", str(tmp_path / "run" / "timeseries.csv"), "--vehicle", str(tmp_path / "bad.toml"), "--offsets", "estimate",
                                 "--out", str(tmp_path / "g.csv")), "offsets.ay_bound", tmp_path / "g.csv")  # fmt: skip
    _assert_clean_failure(vestim("run", "paper", "--seed", "1", "--offsets", "estimate", "--out", str(tmp_path / "h")), "--offsets estimate is not", tmp_path / "h")
    result = vestim("compare", "paper", "--sensors", str(biased), "--offsets", "estimate", "--friction", "known", "--out", str(tmp_path / "compare"))
    assert result.returncode == 0, result.stderr
    assert "sensor offsets learnt online and removed before every estimator; at the end: ax" in result.stdout
    table = pd.read_csv(tmp_path / "compare" / "comparison.csv").set_index("estimator")
    assert table.loc[["smo", "ekf", "ukf"], "rmse_vy"].max() <= 0.05


def test_run_takes_the_vehicle_files_filter_table(tmp_path):
    car = tmp_path / "car.toml"
    car.write_text(vestim("vehicle").stdout)
    loose = tmp_path / "loose.toml"
    loose.write_text(car.read_text() + "\n[filter]\nmeasurement_ay = 3.0\nmeasurement_ax = 3.0\n")
    vy = {}
    for name, path in (("car", car), ("loose", loose)):
        result = vestim("run", "paper", "--dt", "1e-4", "--no-plots", "--observer", "ukf", "--sensors", "esp", "--vehicle", str(path), "--out", str(tmp_path / name))
        assert result.returncode == 0, result.stderr
        vy[name] = json.loads((tmp_path / name / "metrics.json").read_text())["rmse"]["vy"]
    assert vy["loose"] != vy["car"]  # the [filter] table reached the UKF
