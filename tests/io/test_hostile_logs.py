"""Careless and hostile logs: flipped or dead wheel speeds, references without a finite value or with absurd ones, nested
Parquet columns, absurd column-map scales, long headers, control characters in paths, time not in seconds.

Each is refused in one line (exit code 2, nothing written) or estimated correctly, never a traceback.
"""

import json
import math
import warnings

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet
import pytest
from conftest import run_cli as run

from vestim.errors import InputError, VestimWarning
from vestim.io.logs import read_log
from vestim.layout import LOG_REQUIRED, WHEELS
from vestim.physics.params import default_vehicle_text
from vestim.pipeline.log_stream import ErrorSums

OMEGAS = [f"omega_{wheel}" for wheel in WHEELS]


@pytest.fixture()
def drive(paper_log):
    """The paper scenario's drive at 1 kHz: our schema, the road's friction and a reference."""
    return paper_log.copy()


@pytest.fixture()
def vehicle_path(tmp_path):
    path = tmp_path / "car.toml"
    path.write_text(default_vehicle_text())
    return path




def assert_refused(outcome, fragment, folder):
    """Exit code 2, one line ``vestim: error: ...`` holding ``fragment``, and no file but the inputs left in ``folder``."""
    code, _, err = outcome
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("vestim: error: "), err
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in err
    assert not list(folder.glob("out*")), list(folder.glob("out*"))


def commands(log, vehicle_path, folder):
    """The commands that read a log: estimate, compare and validate, each with its output under ``folder`` (out*)."""
    return {
        "estimate": ("estimate", log, "--vehicle", vehicle_path, "--out", folder / "out.csv"),
        "compare": ("compare", log, "--vehicle", vehicle_path, "--out", folder / "out-compare"),
        "validate": ("validate", log, "--vehicle", vehicle_path, "--split", 8, "--trials", 0, "--out", folder / "out-validate"),
    }


@pytest.mark.parametrize("command", ["estimate", "compare", "validate"])
def test_sign_flipped_wheel_speeds_are_named(command, drive, vehicle_path, tmp_path, capsys):
    log = tmp_path / "flipped.csv"
    drive.assign(**{name: -drive[name] for name in OMEGAS}).to_csv(log, index=False)
    assert_refused(run(capsys, *commands(log, vehicle_path, tmp_path)[command]), "column 'omega_fl' has the opposite sign of the vehicle speed", tmp_path)


@pytest.mark.parametrize("reference", [True, False])
def test_one_flipped_wheel_and_dead_wheel_speeds_are_refused(reference, drive, vehicle_path, tmp_path, capsys):
    base = drive if reference else drive.drop(columns=["vx", "vy"])
    flipped, dead = tmp_path / "flipped.csv", tmp_path / "dead.csv"
    base.assign(omega_rr=-base["omega_rr"]).to_csv(flipped, index=False)
    base.assign(**{name: 0.0 for name in OMEGAS}).to_csv(dead, index=False)
    estimate = commands(flipped, vehicle_path, tmp_path)["estimate"]
    assert_refused(run(capsys, *estimate), "column 'omega_rr' has the opposite sign", tmp_path)
    assert_refused(run(capsys, "estimate", dead, *estimate[2:]), "columns 'omega_*' are about zero while the vehicle moves", tmp_path)


def test_a_reference_without_a_finite_value_is_no_reference(drive, vehicle_path, tmp_path, capsys):
    """No finite vx and vy: estimated, not scored, one warning; no finite vy only: scored on vx; compare refuses in one line."""
    log = tmp_path / "blank.csv"
    drive.assign(vx=np.nan, vy=np.nan).to_csv(log, index=False)
    code, out, err = run(capsys, "estimate", log, "--vehicle", vehicle_path, "--out", tmp_path / "est.csv", "--metrics", tmp_path / "m.json")
    assert code == 0, err
    assert err.strip().splitlines() == [f"vestim: warning: {log}: reference columns 'vx' and 'vy' have no finite value: the estimate is not scored against them"]
    assert (tmp_path / "est.csv").is_file() and (tmp_path / "est.manifest.json").is_file() and not (tmp_path / "m.json").exists()
    assert json.loads((tmp_path / "est.manifest.json").read_text())["metrics"] is None
    half = tmp_path / "novy.csv"
    drive.assign(vy=np.nan).to_csv(half, index=False)
    code, out, err = run(capsys, "estimate", half, "--vehicle", vehicle_path, "--out", tmp_path / "half.csv", "--metrics", tmp_path / "half.json")
    assert code == 0 and len(err.strip().splitlines()) == 1 and "'vy' has no finite value" in err, err
    metrics = json.loads((tmp_path / "half.json").read_text())
    written = pd.read_csv(tmp_path / "half.csv")
    assert set(metrics["rmse"]) == {"vx"} and np.isclose(metrics["rmse"]["vx"], np.sqrt(np.mean((written["vx_hat"] - drive["vx"]) ** 2)), rtol=1e-6)
    code, _, err = run(capsys, "compare", log, "--vehicle", vehicle_path, "--out", tmp_path / "cmp")
    assert code == 2 and err.strip().splitlines() == [f"vestim: error: {log}: comparing estimators needs a reference, and column 'vx' has no finite value"]
    assert not (tmp_path / "cmp").exists()


@pytest.mark.parametrize("command", ["estimate", "compare", "validate"])
def test_an_absurd_reference_value_is_refused_naming_its_row(command, drive, vehicle_path, tmp_path, capsys):
    log = tmp_path / "huge.csv"
    drive.assign(vx=drive["vx"].where(drive.index != 500, 1e308)).to_csv(log, index=False)
    assert_refused(run(capsys, *commands(log, vehicle_path, tmp_path)[command]), "column 'vx', row 501: 1e+308 is beyond any physical value", tmp_path)


def test_a_compared_reference_with_gaps_is_scored_where_it_is_finite(drive, vehicle_path, tmp_path, capsys):
    log = tmp_path / "gaps.csv"
    drive.assign(vy=drive["vy"].where(drive.index % 7 != 0)).to_csv(log, index=False)
    code, _, err = run(capsys, "compare", log, "--vehicle", vehicle_path, "--out", tmp_path / "cmp")
    assert code == 0, err
    table = pd.read_csv(tmp_path / "cmp" / "comparison.csv")
    smo = table[table["estimator"] == "smo"].iloc[0]
    assert np.isfinite(smo["rmse_vy"]) and smo["rmse_vy"] < 0.01 and np.isfinite(smo["max_abs_vy"])


def test_error_sums_give_only_finite_numbers():
    """An error whose square overflows a float gives None, not inf: the manifest's JSON takes every number."""
    sums = ErrorSums(["vx", "vy", "beta"])

    class Result:
        vx, vy, sideslip = np.array([1e200, 1e200]), np.array([0.5, 0.5]), np.array([0.0, 0.0])

    sums.add({"vx": np.array([0.0, 0.0]), "vy": np.array([0.0, 0.0])}, Result)
    metrics = sums.metrics(2)
    assert metrics["rmse"]["vx"] is None and metrics["rmse"]["vy"] == 0.5
    json.dumps(metrics, allow_nan=False)


def test_nested_parquet_columns(drive, vehicle_path, tmp_path, capsys):
    """Unused list and struct columns are ignored; a needed one is named in one line."""
    table = pa.Table.from_pandas(drive, preserve_index=False)
    extra = table.append_column("tags", pa.array([[1, 2]] * len(drive), type=pa.list_(pa.int64()))).append_column("meta", pa.array([{"a": 1.0}] * len(drive)))
    pyarrow.parquet.write_table(extra, tmp_path / "extra.parquet")
    code, _, err = run(capsys, "estimate", tmp_path / "extra.parquet", "--vehicle", vehicle_path, "--out", tmp_path / "est.csv")
    assert code == 0 and (tmp_path / "est.csv").is_file(), err
    for kind, values in (("list", pa.array([[1.0]] * len(drive), type=pa.list_(pa.float64()))), ("struct", pa.array([{"a": 1.0}] * len(drive)))):
        path = tmp_path / f"{kind}.parquet"
        pyarrow.parquet.write_table(table.drop(["ax"]).append_column("ax", values), path)
        for command in ("estimate", "compare"):
            assert_refused(run(capsys, *commands(path, vehicle_path, tmp_path)[command]), f"column 'ax' holds values of type {kind}<", tmp_path)


def test_an_absurd_column_map_scale_is_one_line_without_a_numpy_warning(drive, vehicle_path, tmp_path, capsys):
    log = tmp_path / "drive.csv"
    drive.to_csv(log, index=False)
    for scale in ("1e308", "1e-300", "inf", "0"):
        columns = tmp_path / "map.toml"
        columns.write_text(f'[columns.ax]\nname = "ax"\nscale = {scale}\n')
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            outcome = run(capsys, "estimate", log, "--vehicle", vehicle_path, "--columns", columns, "--out", tmp_path / "out.csv")
        assert_refused(outcome, "columns.ax: scale must be a number of magnitude 1e-09 to 1e+09", tmp_path)


def test_long_headers(drive, vehicle_path, tmp_path, capsys):
    """A header beyond 4 KiB is read whole (a CAN log's many channels); one beyond 2 MiB is refused for what it is."""
    channels = pd.DataFrame(0.0, index=range(3000), columns=[f"channel_with_a_long_name_{index:04d}" for index in range(400)])
    wide = pd.concat([channels, drive.iloc[:3000]], axis=1)  # our columns after 12 KB of header
    wide.to_csv(tmp_path / "wide.csv", index=False)
    assert set(read_log(tmp_path / "wide.csv").columns) >= set(LOG_REQUIRED)
    huge = drive.iloc[:3000].copy()
    huge.insert(0, "x" * (3 << 20), 0.0)
    huge.to_csv(tmp_path / "huge.csv", index=False)
    assert_refused(run(capsys, "estimate", tmp_path / "huge.csv", "--vehicle", vehicle_path, "--out", tmp_path / "out.csv"), "the header (line 1) is longer than 2 MiB", tmp_path)


def test_a_newline_in_a_log_path_stays_on_one_line(drive, vehicle_path, tmp_path, capsys):
    folder = tmp_path / "two\nlines"
    folder.mkdir()
    log = folder / "flipped.csv"
    drive.assign(**{name: -drive[name] for name in OMEGAS}).to_csv(log, index=False)
    assert_refused(run(capsys, "estimate", log, "--vehicle", vehicle_path, "--out", tmp_path / "out.csv"), "two\\nlines/flipped.csv: column 'omega_fl'", tmp_path)
    with pytest.raises(InputError) as raised:
        read_log(folder / "none.csv")
    assert "\n" not in str(raised.value) and "two\\nlines" in str(raised.value)


@pytest.mark.parametrize(
    ("factor", "offset", "unit"),
    [(1e3, 0.0, "ms"), (1e3, 10.0, "ms"), (1e6, 0.0, "us"), (1e9, 1.7e9, "ns"), (1e3, 1.7e9, "ms")],
    ids=["ms", "ms-100Hz", "us", "epoch-ns", "epoch-ms"],
)
def test_time_not_in_seconds_is_named(factor, offset, unit, drive, vehicle_path, tmp_path, capsys):
    """Time in ms, us or ns (from 0 or since 1970) is refused naming the unit, or (1 kHz in ms, whose step is 1 Hz's in seconds) warned about."""
    log = tmp_path / "time.csv"
    frame = drive.assign(t=(drive["t"] + offset) * factor)
    if offset == 10.0:  # 100 Hz
        frame = frame.iloc[::10]
    frame.to_csv(log, index=False)
    code, _, err = run(capsys, "estimate", log, "--vehicle", vehicle_path, "--out", tmp_path / "out.csv", "--checks", "off")
    lines = err.strip().splitlines()
    if (factor, offset) == (1e3, 0.0):
        assert code == 0 and len(lines) == 1 and lines[0].startswith("vestim: warning: ") and 'unit = "ms"' in lines[0], err
        return
    assert code == 2 and len(lines) == 1 and lines[0].startswith("vestim: error: ") and f'unit = "{unit}"' in lines[0], err
    assert not (tmp_path / "out.csv").exists()


def test_time_in_seconds_is_accepted_from_1_hz_to_10_khz_and_since_1970(drive, tmp_path):
    for step in (1.0, 0.01, 1e-4):
        frame = drive.iloc[:200].assign(t=np.arange(200) * step)
        frame.to_csv(tmp_path / "rate.csv", index=False)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            read_log(tmp_path / "rate.csv")
        slow = [str(w.message) for w in caught if issubclass(w.category, VestimWarning)]
        assert len(slow) == (1 if step == 1.0 else 0) and all('unit = "ms"' in message for message in slow), slow
    drive.assign(t=drive["t"] + 1.7e9).to_csv(tmp_path / "epoch.csv", index=False)
    assert read_log(tmp_path / "epoch.csv").columns["t"][0] == 1.7e9
    frame = drive.assign(t=drive["t"] * 1e9)
    frame.to_csv(tmp_path / "ns.csv", index=False)
    (tmp_path / "ns.toml").write_text('[columns.t]\nname = "t"\nunit = "ns"\n')
    from vestim.io.columns import load_column_map

    assert math.isclose(read_log(tmp_path / "ns.csv", load_column_map(tmp_path / "ns.toml")).columns["t"][-1], drive["t"].iloc[-1], rel_tol=1e-12)
