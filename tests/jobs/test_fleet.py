"""`vestim estimate` on a fleet: folders and globs, a failed log recorded, resume, the same numbers however scheduled."""

import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vestim.errors import InputError
from vestim.jobs.fleet import estimate_fleet, estimate_path, find_logs
from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
from vestim.physics.params import default_vehicle_text
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp


def vestim(*args):
    return subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Five 5 s logs at 100 Hz in two subfolders (ESP noise, a seed each), one broken log, a vehicle file."""
    root = tmp_path_factory.mktemp("campaign")
    clean = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    for index in range(5):
        noisy = esp(seed=index).apply(clean)
        frame = pd.DataFrame({name: np.asarray(noisy[name]) for name in LOG_REQUIRED + LOG_OPTIONAL}).iloc[:5000:10]
        path = root / "logs" / f"day{index % 2}" / f"drive{index}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(path, index=False)
    (root / "logs" / "day1" / "broken.csv").write_text("t,ax\n0.0,1.0\n")
    (root / "car.toml").write_text(default_vehicle_text())
    return root


def test_folders_are_searched_and_a_signal_folder_is_one_log(campaign, tmp_path):
    logs, fleet = find_logs([campaign / "logs"])
    assert fleet and [log.relative.as_posix() for log in logs] == ["day0/drive0.csv", "day0/drive2.csv", "day0/drive4.csv", "day1/broken.csv",
                                                                  "day1/drive1.csv", "day1/drive3.csv"]  # fmt: skip
    signals = tmp_path / "signals"
    signals.mkdir()
    (signals / "ax.txt").write_text("0\n")
    logs, fleet = find_logs([signals])
    assert not fleet and logs[0].path == signals
    logs, fleet = find_logs([str(campaign / "logs" / "*" / "drive1.csv")])
    assert fleet and [log.relative.as_posix() for log in logs] == ["day1/drive1.csv"]
    assert estimate_path(tmp_path, logs[0]) == tmp_path / "day1" / "drive1_estimate.parquet"
    one, fleet = find_logs([campaign / "logs" / "day0" / "drive0.csv"])
    assert not fleet and len(one) == 1


def test_a_folder_is_searched_for_every_format_a_log_is_read_in(campaign, tmp_path):
    """The one list of formats (vestim.io.readers.LOG_FORMATS): .pq and .mf4 logs are found, .txt signals, .dat and .log files are not logs of a folder."""
    from vestim.io.readers import LOG_FORMATS, LOG_SUFFIXES, log_format

    frame = pd.read_csv(campaign / "logs" / "day0" / "drive0.csv")
    folder = tmp_path / "formats"
    folder.mkdir()
    frame.to_parquet(folder / "a.pq")
    frame.to_parquet(folder / "b.parquet")
    (folder / "notes.dat").write_text("not a log")
    (folder / "build.log").write_text("a program's log, not a candump")
    logs, fleet = find_logs([folder])
    assert fleet and [log.relative.as_posix() for log in logs] == ["a.pq", "b.parquet"]
    assert set(LOG_SUFFIXES) == {suffix for entry in LOG_FORMATS for suffix in entry.suffixes} - {".txt", ".dat", ".log"}
    assert log_format(folder / "a.pq").name == "Parquet" and log_format(folder / "drive").name == "CSV"


@pytest.mark.parametrize(
    "arguments, message",
    [(["nowhere/*.csv"], "no log matches 'nowhere/*.csv'"), (["missing.csv"], "missing.csv: log file not found")],
)
def test_bad_log_arguments_are_named(arguments, message):
    with pytest.raises(InputError, match=message.replace("*", r"\*").replace(".", r"\.")):
        find_logs(arguments)


def test_two_logs_that_would_share_an_estimate_are_refused(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "drive.csv").write_text("t\n0\n")
    with pytest.raises(InputError, match="would both be written to drive_estimate.parquet"):
        find_logs([tmp_path / "a" / "drive.csv", tmp_path / "b" / "drive.csv"])
    logs, _ = find_logs([tmp_path / "a" / "drive.csv", tmp_path / "a" / ".." / "a" / "drive.csv"])  # the same log twice: once
    assert len(logs) == 1


def test_a_fleet_through_the_command_line(campaign, tmp_path):
    out = tmp_path / "out"
    result = vestim("estimate", str(campaign / "logs"), "--vehicle", str(campaign / "car.toml"), "--out", str(out), "--workers", "2", "--report")
    assert result.returncode == 1, result.stderr  # one log failed, the others went on
    table = pd.read_parquet(out / "fleet.parquet").set_index("log")
    assert list(table["status"]) == ["ok", "ok", "ok", "failed", "ok", "ok"]
    assert "missing column 'ay'" in table.loc["day1/broken.csv", "error"] and "failed: day1/broken.csv" in result.stdout
    assert (table.loc[table["status"] == "ok", "samples"] == 500).all() and (table["rmse_vy"].dropna() < 0.1).all()
    assert (out / "fleet.md").read_text().startswith("# Fleet: 6 logs, 5 estimated, 1 failed")
    # each estimate is what `vestim estimate` gives the log alone
    single = tmp_path / "single.parquet"
    assert vestim("estimate", str(campaign / "logs" / "day1" / "drive3.csv"), "--vehicle", str(campaign / "car.toml"), "--out", str(single)).returncode == 0
    assert pd.read_parquet(single).equals(pd.read_parquet(out / "day1" / "drive3_estimate.parquet"))
    assert (out / "day1" / "drive3_estimate.manifest.json").is_file() and (out / "day1" / "drive3_estimate.report.html").is_file()
    from vestim.io.manifest import read_manifest

    assert read_manifest(out)[0].job == "fleet"
    report = (out / "report.html").read_text()
    assert 'data-figure="fleet-errors"' in report and "day1/broken.csv" in report


def test_one_and_two_workers_and_resume_give_the_same_table(campaign, tmp_path):
    from vestim.jobs.fleet import find_logs as found

    logs, _ = found([campaign / "logs"])
    logs = [log for log in logs if "broken" not in log.path.name]
    settings = {}
    one = estimate_fleet(logs, campaign / "car.toml", tmp_path / "one", settings, workers=1)
    two = estimate_fleet(logs, campaign / "car.toml", tmp_path / "two", settings, workers=2)
    assert one.table.drop(columns="estimate").equals(two.table.drop(columns="estimate"))
    for log in logs:
        assert pd.read_parquet(estimate_path(tmp_path / "one", log)).equals(pd.read_parquet(estimate_path(tmp_path / "two", log)))
    estimate_path(tmp_path / "two", logs[2]).unlink()
    resumed = estimate_fleet(logs, campaign / "car.toml", tmp_path / "two", settings, workers=1, resume=True)
    assert resumed.computed == 1 and resumed.table.equals(two.table)  # the resumed logs' warnings too (from the earlier fleet table)
    assert (two.table["warnings"] != "").all()


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--metrics", "m.json"], "--metrics is for one log"),
        (["--out", "fleet.csv"], "the output of several logs is a folder"),
        (["--scheduler", "SCHEDULER"], "cannot reach the dask scheduler"),
    ],
)
def test_bad_fleet_arguments_are_one_line(campaign, tmp_path, extra, message):
    extra = [f"tcp://127.0.0.1:{_free_port()}" if item == "SCHEDULER" else str(tmp_path / item) if item.endswith((".json", ".csv")) else item for item in extra]
    result = vestim("estimate", str(campaign / "logs"), "--vehicle", str(campaign / "car.toml"), *extra)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert not Path("runs/fleet").exists() or extra[0] != "--scheduler"


def test_no_log_matches_is_one_line(tmp_path):
    result = vestim("estimate", str(tmp_path / "*.parquet"), "--vehicle", str(tmp_path / "car.toml"))
    assert result.returncode == 2 and "no log matches" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_a_logs_warnings_are_in_the_fleet_table(campaign, tmp_path):
    source = pd.read_csv(campaign / "logs" / "day0" / "drive0.csv")
    folder = tmp_path / "logs"
    folder.mkdir()
    source.to_csv(folder / "fine.csv", index=False)
    source.assign(**{f"omega_{w}": source[f"omega_{w}"] * 0.92 for w in ("fl", "fr", "rl", "rr")}).to_csv(folder / "radius.csv", index=False)
    logs, _ = find_logs([folder])
    table = estimate_fleet(logs, campaign / "car.toml", tmp_path / "out", {}, workers=1).table.set_index("log")
    # the campaign's car.toml has the paper's [observer], which would limit-cycle at these logs' 100 Hz: said for both logs
    assert "would limit-cycle at the log's 100 Hz" in table.loc["fine.csv", "warnings"] and "reference vx" not in table.loc["fine.csv", "warnings"]
    assert "below the reference vx" in table.loc["radius.csv", "warnings"] and table.loc["radius.csv", "status"] == "ok"


def test_outputs_inside_the_folder_are_not_taken_for_logs(campaign, tmp_path):
    import shutil

    folder = tmp_path / "logs"
    shutil.copytree(campaign / "logs" / "day0", folder)
    estimate_fleet(find_logs([folder])[0], campaign / "car.toml", folder / "earlier", {}, workers=1)  # an output inside the folder
    from vestim.jobs.common import record_output
    from vestim.physics.params import load_vehicle_file

    record_output(folder / "earlier", "fleet", {"fleet": "fleet.parquet"}, load_vehicle_file(campaign / "car.toml"))
    single = folder / "renamed.parquet"
    assert vestim("estimate", str(folder / "drive0.csv"), "--vehicle", str(campaign / "car.toml"), "--out", str(single)).returncode == 0
    logs, _ = find_logs([folder])
    assert [log.relative.as_posix() for log in logs] == ["drive0.csv", "drive2.csv", "drive4.csv"]
