"""Sizes, steps and initial states a command refuses up front: one line, exit code 2, no output left."""

import pytest

from vestim.cli.main import main
from vestim.physics.params import default_vehicle_text

#: Anything with more plant steps than the simulations take (the paper's 15 s at 1e-12 s: 1.5e13 steps).
TINY_STEP = "1e-12"


def refused(capsys, *arguments) -> str:
    """Run ``vestim arguments`` in-process: it must exit with code 2 and print one line ``vestim: error: ...``, which is returned."""
    with pytest.raises(SystemExit) as exiting:
        main(list(arguments))
    assert exiting.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("vestim: error:"), lines
    return lines[0]


@pytest.mark.parametrize(
    "command, message",
    [
        (["run", "paper", "--dt", "0"], "the plant step must be a finite number of seconds > 0, got '0'"),
        (["run", "paper", "--dt", "nan"], "the plant step must be a finite number of seconds > 0, got 'nan'"),
        (["run", "paper", "--dt", "-1"], "the plant step must be a finite number of seconds > 0, got '-1'"),
        (["run", "paper", "--dt", "inf"], "the plant step must be a finite number of seconds > 0, got 'inf'"),
        (["run", "paper", "--dt", TINY_STEP], "plant step dt = 1e-12 s is too small for scenario 'paper' (15 s)"),
        (["compare", "paper", "--dt", TINY_STEP], "plant step dt = 1e-12 s is too small for scenario 'paper'"),
        (["reliability", "--case", "dropout", "--dt", TINY_STEP], "plant step dt = 1e-12 s is too small for scenario 'paper'"),
        (["sweep", "paper", "--runs", "2", "--dt", "nan"], "the plant step must be a finite number of seconds > 0"),
        (["sweep", "paper", "--runs", "2", "--dt", "0"], "the plant step must be a finite number of seconds > 0"),
        (["sweep", "paper", "--runs", "2", "--dt", "-1"], "the plant step must be a finite number of seconds > 0"),
        (["sweep", "paper", "--runs", "2", "--dt", TINY_STEP], "plant step dt = 1e-12 s is too small for scenario 'paper'"),
        (["sweep", "paper", "--runs", "1000000000000"], "the number of runs must be a whole number from 1 to 1e+06"),
        (["sweep", "paper", "--runs", "2", "--workers", "100000"], "--workers must be a whole number from 1 to"),
    ],
)
def test_steps_runs_and_workers_are_bounded(tmp_path, capsys, command, message):
    out = tmp_path / "out"
    assert message in refused(capsys, *command, "--out", str(out))
    assert not out.exists()


def test_a_fleet_with_more_workers_than_the_machine_takes_is_refused(tmp_path, capsys):
    (tmp_path / "car.toml").write_text(default_vehicle_text())
    for name in ("a.csv", "b.csv"):
        (tmp_path / name).write_text("t\n0\n")
    out = tmp_path / "out"
    line = refused(capsys, "estimate", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--vehicle", str(tmp_path / "car.toml"), "--out", str(out), "--workers", "100000")
    assert "--workers must be a whole number from 1 to" in line and not out.exists()


@pytest.mark.parametrize(
    "initial, message",
    [("1e308,0,0", "--init: vx = 1e+308 m/s is not a vehicle's"), ("20,0,50", "--init: yaw rate = 50 rad/s is not a vehicle's"), ("nan,0,0", "--init must be three numbers")],
)
def test_an_implausible_initial_state_is_refused(tmp_path, capsys, initial, message):
    out = tmp_path / "drive_estimate.csv"
    assert message in refused(capsys, "estimate", str(tmp_path / "drive.csv"), "--vehicle", str(tmp_path / "car.toml"), "--init", initial, "--out", str(out))
    assert not out.exists()


def test_an_envelope_of_too_many_points_is_refused(tmp_path, capsys):
    envelope = tmp_path / "envelope.toml"
    envelope.write_text("[sampling]\npoints = 1000000000000\n")
    assert "sampling.points must be an integer from 10 to 1e+05, got 1000000000000" in refused(capsys, "stability", "--envelope", str(envelope), "--trials", "0")


def test_a_run_whose_plant_diverges_writes_nothing(tmp_path, capsys):
    heavy = tmp_path / "heavy.toml"
    text = default_vehicle_text()
    assert "mass = 1500.0" in text
    heavy.write_text(text.replace("mass = 1500.0", "mass = 1e30"))
    out = tmp_path / "out"
    line = refused(capsys, "run", "paper", "--vehicle", str(heavy), "--dt", "1e-4", "--no-plots", "--out", str(out))
    assert "the simulated truth of scenario 'paper' is not finite from t = " in line and "(the plant diverged)" in line
    assert not out.exists()
