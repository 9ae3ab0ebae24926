"""A fleet under hostile and careless input: a worker killed mid-log, settings changed on --resume, log names that break Markdown."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from vestim.errors import InputError
from vestim.jobs.fleet import estimate_fleet, find_logs, fleet_markdown
from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
from vestim.physics.params import default_vehicle_text
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp

#: The log the poisoned workers die on.
POISON = "poison"
#: Run by every worker of the test's cluster as it starts: the worker kills itself (SIGKILL, as the OOM killer does) when it reads the poisoned log.
KILLING_PRELOAD = f"""
import os, signal
import vestim.jobs.logs as logs



def _dies_on_poison(estimate):
    def estimate_or_die(path, *arguments, **keywords):
        if "{POISON}" in str(path):
            os.kill(os.getpid(), signal.SIGKILL)
        return estimate(path, *arguments, **keywords)

    estimate_or_die.dies_on_poison = True
    return estimate_or_die


if not getattr(logs.estimate_log_file, "dies_on_poison", False):  # the preload may run twice in a worker
    logs.estimate_log_file = _dies_on_poison(logs.estimate_log_file)
"""


def vestim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True, timeout=300, cwd=cwd)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Three 5 s logs at 100 Hz (ESP noise, a seed each) and a vehicle file."""
    root = tmp_path_factory.mktemp("fleet")
    clean = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    for index, name in enumerate(("drive0", POISON, "drive2")):
        noisy = esp(seed=index).apply(clean)
        frame = pd.DataFrame({column: np.asarray(noisy[column]) for column in LOG_REQUIRED + LOG_OPTIONAL}).iloc[:5000:10]
        (root / "logs").mkdir(exist_ok=True)
        frame.to_csv(root / "logs" / f"{name}.csv", index=False)
    (root / "car.toml").write_text(default_vehicle_text())
    return root


def test_a_worker_killed_on_one_log_fails_that_log_only(fleet, tmp_path):
    import dask
    from dask.distributed import LocalCluster

    preload = tmp_path / "killing_preload.py"
    preload.write_text(KILLING_PRELOAD)
    logs, _ = find_logs([fleet / "logs"])
    out = tmp_path / "out"
    # a task whose worker dies twice is given up (dask's default gives it four workers); one task per worker at a time
    with dask.config.set({"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0}):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, preload=[str(preload)]) as cluster:
            result = estimate_fleet(logs, fleet / "car.toml", out, {}, workers=2, scheduler=cluster.scheduler_address)
    table = result.table.set_index("log")
    assert table.loc[f"{POISON}.csv", "status"] == "failed" and "its worker died while estimating it (KilledWorker" in table.loc[f"{POISON}.csv", "error"]
    assert list(table.loc[["drive0.csv", "drive2.csv"], "status"]) == ["ok", "ok"] and result.failed == 1
    assert pd.read_parquet(out / "fleet.parquet").set_index("log").loc[f"{POISON}.csv", "status"] == "failed"
    assert f"`{POISON}.csv` | failed" in (out / "fleet.md").read_text()



def test_a_resume_with_other_settings_is_refused_in_one_line(fleet, tmp_path):
    out = tmp_path / "out"
    logs = str(fleet / "logs" / "drive*.csv")
    first = vestim("estimate", logs, "--vehicle", str(fleet / "car.toml"), "--out", str(out), "--workers", "1")
    assert first.returncode == 0, first.stderr
    manifest = (out / "drive0_estimate.manifest.json").read_text()
    other = tmp_path / "other.toml"
    other.write_text(default_vehicle_text().replace("mass = 1500.0", "mass = 1600.0"))
    assert other.read_text() != default_vehicle_text()
    for extra, setting in ((["--vehicle", str(other), "--observer", "ukf"], "vehicle"), (["--vehicle", str(fleet / "car.toml"), "--observer", "ukf"], "observer"),
                           (["--vehicle", str(fleet / "car.toml"), "--offsets", "estimate"], "offsets")):  # fmt: skip
        resumed = vestim("estimate", logs, *extra, "--out", str(out), "--workers", "1", "--resume")
        lines = resumed.stderr.strip().splitlines()
        assert resumed.returncode == 2 and len(lines) == 1 and lines[0].startswith("vestim: error:"), resumed.stderr
        assert f"--resume with another {setting} than its outputs were made with" in lines[0]
    assert (out / "drive0_estimate.manifest.json").read_text() == manifest  # nothing estimated again
    assert json.loads((out / "manifest.json").read_text())["settings"]["observer"] == "smo"
    same = vestim("estimate", logs, "--vehicle", str(fleet / "car.toml"), "--out", str(out), "--workers", "1", "--resume")
    assert same.returncode == 0 and "(0 estimated now, 0 failed)" in same.stdout, same.stderr


def test_log_names_that_break_markdown_are_escaped_in_fleet_md():
    names = ["a|b.csv", "tick`s.csv", "two\nlines.csv"]
    table = pd.DataFrame([{"log": name, "status": "failed", "error": f"{name}: bad | worse", "warnings": "", "samples": 0, "duration_s": np.nan, "flagged_samples": 0,
                           "rmse_vx": np.nan, "rmse_vy": np.nan, "rmse_beta": np.nan} for name in names])  # fmt: skip
    lines = fleet_markdown(table).splitlines()
    rows = lines[4:]
    assert len(rows) == len(names)  # the newline did not make a row of its own
    assert rows[0].startswith("| `a\\|b.csv` | failed |") and rows[0].endswith("| a\\|b.csv: bad \\| worse |")
    assert rows[1].startswith("| ``tick`s.csv`` | failed |") and "tick\\`s.csv: bad" in rows[1]
    assert rows[2].startswith("| `two\\nlines.csv` | failed |")
    for row in rows:  # every row has the header's nine cells: no unescaped pipe inside a cell
        assert len([cell for cell in row.replace("\\|", "").split("|")][1:-1]) == 9


def test_too_many_workers_are_refused_before_anything_is_written(fleet, tmp_path):
    out = tmp_path / "out"
    logs, _ = find_logs([fleet / "logs"])
    with pytest.raises(InputError, match="--workers must be a whole number from 1 to"):
        estimate_fleet(logs, fleet / "car.toml", out, {}, workers=10_000)
    assert not out.exists()
