"""`vestim estimate` and `estimation.estimate`: results, missing samples, and every bad input."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from vestim.errors import InputError
from vestim.estimators import run_smo
from vestim.io.logs import read_log
from vestim.layout import STD_COLUMNS, FRICTION_COLUMNS, LOG_REQUIRED, VX_SOURCE_COLUMN, VY_WEIGHT_COLUMN
from vestim.physics.params import default_vehicle_text
from vestim.pipeline.log_estimate import estimate
from vestim.pipeline.steps import scenario_rows as measurements_from


@pytest.fixture()
def drive(paper_log):
    """The paper scenario's drive at 1 kHz: our schema, the road's friction and a reference."""
    return paper_log.copy()


@pytest.fixture()
def files(tmp_path, drive):
    vehicle = tmp_path / "car.toml"
    vehicle.write_text(default_vehicle_text())
    return tmp_path, vehicle


def vestim(*args):
    return subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True)


def test_estimate_equals_the_observer_on_the_same_samples(drive, tmp_path, vehicle):
    path = tmp_path / "drive.csv"
    drive.to_csv(path, index=False)
    outcome = estimate(read_log(path), vehicle, safety_net="off")  # the observer's estimate as it is
    c = {name: drive[name].to_numpy() for name in drive.columns}
    direct = run_smo(vehicle, c["t"], measurements_from(c))
    assert np.array_equal(outcome.result.vx, direct.vx) and np.array_equal(outcome.result.vy, direct.vy)
    assert set(outcome.result.status) == {"ok"}
    assert outcome.metrics["rmse"]["vy"] < 0.01 and outcome.metrics["rmse"]["vx"] < 0.01
    assert set(outcome.metrics["rmse"]) == {"vx", "vy", "beta"}


def test_the_summary_says_how_the_safety_net_led(drive, files):
    folder, vehicle = files
    log = folder / "drive.parquet"
    drive.to_parquet(log)
    netted = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(folder / "net.parquet"))
    alone = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(folder / "alone.parquet"), "--safety-net", "off")
    assert netted.returncode == 0 and alone.returncode == 0, netted.stderr + alone.stderr
    out = pd.read_parquet(folder / "net.parquet")
    share, kept = np.mean(out["vx_source"] == "wheels"), out["vy_weight"].mean()
    assert f"safety net: wheels lead vx on {100 * share:.0f}% of the samples, vy kept {kept:.2f} on average;" in netted.stdout
    assert 0.0 < share < 1.0  # the paper's drive rolls freely, then brakes and drives
    assert "safety net: off;" in alone.stdout and "vx_source" not in pd.read_parquet(folder / "alone.parquet")


def test_cli_writes_the_estimate_and_metrics(drive, files):
    folder, vehicle = files
    log = folder / "drive.csv"
    drive.to_csv(log, index=False)
    result = vestim("estimate", str(log), "--vehicle", str(vehicle), "--metrics", str(folder / "m.json"))
    assert result.returncode == 0, result.stderr
    out = pd.read_csv(folder / "drive_estimate.csv")
    assert list(out.columns) == ["t", "vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", *STD_COLUMNS, "status", VX_SOURCE_COLUMN, VY_WEIGHT_COLUMN, *FRICTION_COLUMNS]
    assert (out[list(STD_COLUMNS)] > 0).all().all()  # an interval at every sample
    assert set(out["friction_status"]) == {"known"}  # the log has mu_* columns: the friction is known
    assert np.allclose(out["beta_hat"], np.arctan2(out["vy_hat"], out["vx_hat"]))
    metrics = json.loads((folder / "m.json").read_text())
    assert np.isclose(metrics["rmse"]["vx"], np.sqrt(np.mean((out["vx_hat"] - drive["vx"]) ** 2)), rtol=1e-6) and metrics["rmse"]["vy"] < 0.01
    assert "RMSE" in result.stdout
    parquet = folder / "est.parquet"
    result = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(parquet), "--init", "20,0.5,0.1")
    assert result.returncode == 0, result.stderr
    frame = pd.read_parquet(parquet)
    assert frame["vx_hat"].iloc[0] == 20.0 and frame["vy_hat"].iloc[0] == 0.5


def test_five_percent_nan_runs_flagged_and_finite(drive, files):
    folder, vehicle = files
    rng = np.random.default_rng(11)
    broken = drive.copy()
    rows = rng.choice(len(broken), int(0.05 * len(broken)), replace=False)
    columns = rng.choice(["ax", "ay", "yaw_rate", "omega_fl", "omega_rr", "steer"], rows.size)
    for row, column in zip(rows, columns):
        broken.loc[row, column] = np.nan
    log = folder / "gaps.csv"
    broken.to_csv(log, index=False)
    result = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(folder / "gaps_est.csv"))
    assert result.returncode == 0, result.stderr
    out = pd.read_csv(folder / "gaps_est.csv")
    assert len(out) == len(drive)
    assert np.all(np.isfinite(out[["vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat"]].to_numpy()))
    flagged = out["status"] != "ok"
    assert flagged.sum() == len(set(rows))
    assert set(np.flatnonzero(flagged)) == set(rows)
    assert all(s.startswith("held:") for s in out["status"][flagged])
    late = drive["t"] > 2.0
    assert np.sqrt(np.mean((out["vy_hat"][late] - drive["vy"][late]) ** 2)) < 0.05


def _assert_refused(result, fragment, *absent):
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert fragment in lines[0], lines[0]
    for path in absent:
        assert not path.exists()


def _write(frame, path):
    frame.to_csv(path, index=False)
    return path


BAD = {
    "missing column": (lambda d: d.drop(columns=["omega_rr"]), "missing column 'omega_rr'"),
    "non-numeric": (lambda d: d.astype({"ax": object}).assign(ax=lambda f: f["ax"].where(f.index != 16, "fast")), "column 'ax', row 17: 'fast' is not a number"),
    "time not increasing": (lambda d: d.assign(t=lambda f: f["t"].where(f.index != 100, f["t"].iloc[99])), "column 't', row 101"),
    "steer in degrees": (lambda d: d.assign(steer=np.rad2deg(d["steer"])), "column 'steer'"),
    "steering-wheel angle": (lambda d: d.assign(steer=d["steer"] * 15.8), "steering-wheel angle"),
    "yaw rate in deg/s": (lambda d: d.assign(yaw_rate=np.rad2deg(d["yaw_rate"])), "deg/s"),
    "wheel speeds in m/s": (lambda d: d.assign(**{f"omega_{w}": d[f"omega_{w}"] * 0.31 for w in ("fl", "fr", "rl", "rr")}), "circumferential speeds in m/s given without a unit"),
    "wheel speeds in km/h": (lambda d: d.assign(**{f"omega_{w}": d[f"omega_{w}"] * 0.31 * 3.6 for w in ("fl", "fr", "rl", "rr")}), "circumferential speeds in km/h given without a unit"),
    "wheel speeds in m/s, no reference": (lambda d: d.drop(columns=["vx", "vy"]).assign(**{f"omega_{w}": d[f"omega_{w}"] * 0.31 for w in ("fl", "fr", "rl", "rr")}), "in m/s given without a unit"),
    "yaw rate with SAE sign": (lambda d: d.assign(yaw_rate=-d["yaw_rate"]), "a sign-flipped yaw rate"),
    "too many gaps": (lambda d: d.assign(ax=d["ax"].where(d.index % 4 != 0)), "25.0% of the samples miss a measurement"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_logs_are_refused_in_one_line(case, drive, files):
    folder, vehicle = files
    change, fragment = BAD[case]
    log = _write(change(drive.copy()), folder / "bad.csv")
    out = folder / "bad_estimate.csv"
    _assert_refused(vestim("estimate", str(log), "--vehicle", str(vehicle)), fragment, out)
    assert str(log) in vestim("estimate", str(log), "--vehicle", str(vehicle)).stderr


@pytest.mark.parametrize("reference", [True, False])
def test_a_wheel_radius_a_few_percent_off_is_a_warning_not_a_refusal(drive, files, reference):
    """8% between wheel speeds and vehicle speed matches no unit: warned about (default), refused with --checks strict, silent with off."""
    folder, vehicle = files
    changed = drive.assign(**{f"omega_{w}": drive[f"omega_{w}"] * 0.92 for w in ("fl", "fr", "rl", "rr")})
    if not reference:
        changed = changed.drop(columns=["vx", "vy"])
    log = _write(changed, folder / f"radius-{reference}.csv")
    out = folder / f"radius-{reference}_estimate.csv"
    result = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(out))
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if line.strip()]
    evidence = "the reference vx" if reference else "the integral of ax"
    assert len(warnings) == 1 and warnings[0].startswith("vestim: warning: ") and f"below {evidence}" in warnings[0], result.stderr
    assert "wheel_radius too small" in warnings[0] and out.is_file()
    manifest = json.loads(out.with_name(out.stem + ".manifest.json").read_text())
    assert manifest["settings"]["warnings"] == [warnings[0].removeprefix("vestim: warning: ")]  # where a reader of the output finds it
    from vestim.report.build import build_report

    page = build_report(out)
    assert "<h2>Warnings</h2>" in page and "wheel_radius too small" in page
    if reference:  # compare needs the reference; its manifest keeps the warnings too
        compared = folder / "compare"
        result = vestim("compare", str(log), "--vehicle", str(vehicle), "--out", str(compared))
        assert result.returncode == 0, result.stderr
        recorded = json.loads((compared / "manifest.json").read_text())["settings"]["warnings"]
        assert any("wheel_radius too small" in line for line in recorded), recorded
    out.unlink()
    _assert_refused(vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(out), "--checks", "strict"), "disagree with the vehicle speed", out)
    silent = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(out), "--checks", "off")
    assert silent.returncode == 0 and silent.stderr.strip() == ""


def test_unit_mistakes_are_refused_whatever_the_checks_but_off(drive, files):
    folder, vehicle = files
    log = _write(drive.assign(**{f"omega_{w}": drive[f"omega_{w}"] * 0.31 * 3.6 for w in ("fl", "fr", "rl", "rr")}), folder / "kmh.csv")
    out = folder / "kmh_estimate.csv"
    for checks in ("strict", "warn"):
        _assert_refused(vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(out), "--checks", checks), "circumferential speeds in km/h given without a unit", out)
    assert vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(out), "--checks", "off").returncode == 0


def test_other_bad_inputs(drive, files):
    folder, vehicle = files
    out = folder / "x_estimate.csv"
    empty = folder / "empty.csv"
    empty.write_text("")
    _assert_refused(vestim("estimate", str(empty), "--vehicle", str(vehicle), "--out", str(out)), "empty file", out)
    header = folder / "header.csv"
    header.write_text(",".join(LOG_REQUIRED) + "\n")
    _assert_refused(vestim("estimate", str(header), "--vehicle", str(vehicle), "--out", str(out)), "no data rows", out)
    _assert_refused(vestim("estimate", str(folder / "none.csv"), "--vehicle", str(vehicle), "--out", str(out)), "log file not found", out)
    garbage = folder / "garbage.parquet"
    garbage.write_bytes(b"\x00\x01 not parquet at all")
    _assert_refused(vestim("estimate", str(garbage), "--vehicle", str(vehicle), "--out", str(out)), "not a readable Parquet file", out)
    log = _write(drive, folder / "good.csv")
    bad_vehicle = folder / "bad.toml"
    bad_vehicle.write_text(default_vehicle_text().replace("mass = 1500.0", "mass = -1500.0"))
    _assert_refused(vestim("estimate", str(log), "--vehicle", str(bad_vehicle), "--out", str(out)), "vehicle.mass must be > 0", out)
    _assert_refused(vestim("estimate", str(log), "--vehicle", str(vehicle), "--init", "1,2", "--out", str(out)), "--init must be three numbers", out)
    _assert_refused(vestim("estimate", str(log), "--vehicle", str(vehicle), "--columns", str(folder / "none.toml"), "--out", str(out)), "column map not found", out)
    duplicated = folder / "dup.csv"
    duplicated.write_text("t,ax,ax\n0,1,2\n")
    _assert_refused(vestim("estimate", str(duplicated), "--vehicle", str(vehicle), "--out", str(out)), "appears more than once", out)


def test_missing_values_library_errors(drive, tmp_path, vehicle):
    broken = drive.copy()
    broken["ay"] = np.nan
    path = _write(broken, tmp_path / "noay.csv")
    with pytest.raises(InputError, match="no valid sample"):
        estimate(read_log(path), vehicle)


def test_estimate_takes_a_dataframe(drive, vehicle, tmp_path):
    from_frame = estimate(drive, vehicle)
    path = _write(drive, tmp_path / "d.csv")
    from_file = estimate(read_log(path), vehicle)
    assert np.array_equal(from_frame.result.vy, from_file.result.vy)
    with pytest.raises(InputError, match="missing column 'steer'"):
        estimate(drive.drop(columns=["steer"]), vehicle)
    with pytest.raises(InputError, match="column 'ax', row 3"):
        estimate(drive.astype({"ax": object}).assign(ax=lambda f: f["ax"].where(f.index != 2, "x")), vehicle)


@pytest.mark.parametrize("observer", ("smo", "ekf", "ukf"))
def test_a_log_in_parts_gives_what_it_gives_whole(observer, drive, vehicle):
    """Parts of every size, with held (NaN) and skipped (implausible) samples across their edges, and irregular steps."""
    from vestim.estimators import get
    from vestim.pipeline.log_estimate import estimate_in_parts
    from vestim.pipeline.rows import held_signals

    frame = drive.iloc[:4000].copy()
    frame = frame.iloc[np.sort(np.random.default_rng(5).choice(len(frame), 3000, replace=False))]  # irregular steps
    frame.loc[frame.index[[10, 11, 999, 1000, 1001, 2047]], "ay"] = 500.0  # implausible: skipped
    frame.loc[frame.index[[0, 1, 1500, 2999]], "omega_fl"] = np.nan  # held
    columns = {name: frame[name].to_numpy() for name in frame.columns}
    signals = held_signals(columns, nominal_mu=vehicle.nominal_mu)
    estimator = get(observer)
    whole = estimator.run(vehicle, columns["t"], signals.rows())
    for size in (1, 7, 1000, 4096):
        in_parts = estimate_in_parts(estimator, vehicle, columns["t"], signals, part_samples=size)
        for state in ("vx", "vy", "yaw_rate"):
            np.testing.assert_array_equal(getattr(in_parts, state), getattr(whole, state))
        assert list(in_parts.status) == list(whole.status)
    assert "skipped" in set(whole.status)


def test_a_log_without_friction_columns_is_told_the_nominal_friction_unless_asked(drive, files):
    """The default is ``known`` (docs/generalization.md); ``--friction estimate`` adapts it."""
    folder, vehicle = files
    log = folder / "no_mu.csv"
    drive.drop(columns=["mu_fl", "mu_fr", "mu_rl", "mu_rr"]).to_csv(log, index=False)
    result = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(folder / "est.csv"))
    assert result.returncode == 0, result.stderr
    assert "friction known" in result.stdout
    assert set(pd.read_csv(folder / "est.csv")["friction_status"]) == {"known"}
    assert json.loads((folder / "est.manifest.json").read_text())["settings"]["friction"] == "known"
    estimated = vestim("estimate", str(log), "--vehicle", str(vehicle), "--out", str(folder / "mu.csv"), "--friction", "estimate")
    assert estimated.returncode == 0, estimated.stderr
    assert "friction estimated (mu_hat" in estimated.stdout
    assert set(pd.read_csv(folder / "mu.csv")["friction_status"]) == {"adapting", "frozen"}
    assert json.loads((folder / "mu.manifest.json").read_text())["settings"]["friction"] == "estimate"


def test_bad_friction_settings_are_one_line_errors_and_write_nothing(drive, files):
    folder, vehicle = files
    log = folder / "drive.csv"
    drive.to_csv(log, index=False)
    bad = folder / "bad.toml"
    bad.write_text(default_vehicle_text() + "\n[friction]\nlower = 1.5\nupper = 1.0\n")
    for arguments, fragment in (
        (("--vehicle", str(bad), "--friction", "estimate"), "friction bounds"),
        (("--vehicle", str(vehicle), "--friction", "guess"), "'--friction'"),
    ):
        result = vestim("estimate", str(log), *arguments, "--out", str(folder / "out.csv"))
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1 and fragment in result.stderr, result.stderr
        assert not (folder / "out.csv").exists()
