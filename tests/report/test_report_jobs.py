"""Every job's output gets its manifest, and its report through ``--report`` or `vestim report`; damaged outputs are one line."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vestim.io.manifest import read_manifest
from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
from vestim.report import build_report
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

VEHICLE = Path(__file__).resolve().parents[2] / "src" / "vestim" / "data" / "default_vehicle.toml"
JOBS_WITH_REPORT = ("run", "estimate", "compare", "validate", "sweep", "reliability")


def vestim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "vestim", *args], capture_output=True, text=True, cwd=cwd)


def figure_ids(html: str) -> list[str]:
    return re.findall(r'data-figure="([^"]+)"', html)


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory):
    """The paper scenario's 1 kHz sensors with the truth, as a user's log (CSV)."""
    columns = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    folder = tmp_path_factory.mktemp("log")
    path = folder / "paper.csv"
    pd.DataFrame({name: columns[name] for name in LOG_REQUIRED + LOG_OPTIONAL}).to_csv(path, index=False)
    return path


@pytest.mark.parametrize("job", JOBS_WITH_REPORT)
def test_every_job_has_a_report_option(job):
    result = vestim(job, "--help")
    assert result.returncode == 0 and "--report" in result.stdout


def test_run_report_from_the_job_and_from_the_folder_are_the_same_page(tmp_path):
    from vestim.jobs.run import run_and_write

    out = tmp_path / "run"
    summary = run_and_write("paper", out, dt=1e-4, plots=False, report=True, command="vestim run paper --dt 1e-4 --report")
    assert f"report in {out / 'report.html'}" in summary
    manifest, _ = read_manifest(out)
    assert manifest.job == "run" and manifest.settings["scenario"] == "paper" and manifest.command.startswith("vestim run paper")
    html = (out / "report.html").read_text()
    assert figure_ids(html) == ["estimates", "errors", "inputs", "further-estimates"]  # further: the friction the observer used
    assert "vestim run paper --dt 1e-4 --report" in html and "mass = 1500.0" in html
    assert build_report(out) == html  # the same function made both


def test_estimate_report_sits_beside_the_estimate(paper_log, tmp_path):
    import shutil

    log = tmp_path / paper_log.name  # the report reads the log only inside the estimate's folder
    shutil.copy(paper_log, log)
    out = tmp_path / "est.parquet"
    result = vestim("estimate", str(log), "--vehicle", str(VEHICLE), "--out", str(out), "--report")
    assert result.returncode == 0, result.stderr
    report = tmp_path / "est.report.html"
    assert report.is_file() and f"report in {report}" in result.stdout
    manifest, _ = read_manifest(out)
    assert set(manifest.metrics["rmse"]) == {"vx", "vy", "beta"} and manifest.metrics["rmse"]["vy"] < 0.05  # errors against the log's reference
    html = report.read_text()
    assert figure_ids(html) == ["estimates", "errors", "inputs", "further-estimates", "status"]  # further: the friction used
    assert "Errors against the log" in html and "friction estimates" in html


def test_compare_writes_the_estimates_side_by_side(tmp_path):
    from vestim.estimators import estimators
    from vestim.jobs.studies import compare_and_write

    out = tmp_path / "cmp"
    compare_and_write("paper", out_dir=out, dt=1e-3, report=True)
    table = pd.read_parquet(out / "estimates.parquet")
    for estimator in estimators("estimator", "reference"):
        for state in estimator.estimates:
            assert f"{estimator.name}.{state}_hat" in table.columns
    errors = table["smo.vx_hat"] - table["vx"]
    comparison = pd.read_csv(out / "comparison.csv").set_index("estimator")
    scored = table["t"] >= 2.0
    assert np.sqrt(np.mean(errors[scored] ** 2)) == pytest.approx(comparison.loc["smo", "rmse_vx"], rel=1e-9)
    assert figure_ids((out / "report.html").read_text()) == ["estimates", "errors", "inputs", "further-estimates", "status"]


def test_sweep_and_reliability_reports(tmp_path):
    from vestim.jobs.studies import reliability_and_write, sweep_and_write

    sweep = tmp_path / "sweep"
    summary = sweep_and_write("paper-mu", 4, workers=1, out_dir=sweep, report=True)
    html = (sweep / "report.html").read_text()
    assert figure_ids(html) == ["histograms", "influence"]
    seeds = pd.read_parquet(sweep / "runs.parquet")["seed"]
    worst = json.loads((sweep / "summary.json").read_text())["worst_runs"][0]
    assert f"vestim run paper-mu --seed {worst['seed']}" in html and f"vestim run paper-mu --seed {worst['seed']}" in summary
    assert worst["seed"] in set(seeds)
    reliability = tmp_path / "rel"
    reliability_and_write(reliability, ["dropout"], report=True)
    html = (reliability / "report.html").read_text()
    assert figure_ids(html) == ["recovery", "errors-during"] and "dropout" in html


def _assert_one_line_error(result, fragment):
    assert result.returncode == 2, result.stdout
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], result.stderr


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    from vestim.jobs.run import run_and_write

    out = tmp_path_factory.mktemp("finished") / "run"
    run_and_write("paper", out, dt=1e-3, plots=False)
    return out


def _copy(folder, tmp_path):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(folder, target)
    return target


def test_a_folder_that_is_no_vestim_output_is_one_line(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    _assert_one_line_error(vestim("report", str(tmp_path)), "not a vestim output")
    _assert_one_line_error(vestim("report", str(tmp_path / "missing")), "no such file or folder")
    assert not (tmp_path / "report.html").exists()


@pytest.mark.parametrize(
    "damage, fragment",
    [
        (lambda out: (out / "timeseries.csv").unlink(), "timeseries.csv: damaged output (listed in the manifest, missing)"),
        (lambda out: (out / "metrics.json").write_text("{truncated"), "metrics.json: damaged output (not JSON"),
        (lambda out: (out / "timeseries.csv").write_text("a,b\n1,2\n"), "timeseries.csv: damaged output (no column 't')"),
        (lambda out: (out / "manifest.json").write_text('{"format": "vestim-output"'), "damaged manifest"),
    ],
)
def test_a_damaged_output_is_one_line_and_no_report(finished_run, tmp_path, damage, fragment):
    out = _copy(finished_run, tmp_path)
    damage(out)
    _assert_one_line_error(vestim("report", str(out)), fragment)
    assert not (out / "report.html").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_an_estimate_whose_log_is_gone_is_one_line(paper_log, tmp_path):
    import shutil

    log = tmp_path / "moved.csv"
    shutil.copy(paper_log, log)
    out = tmp_path / "est.csv"
    assert vestim("estimate", str(log), "--vehicle", str(VEHICLE), "--out", str(out)).returncode == 0
    log.unlink()
    _assert_one_line_error(vestim("report", str(out)), "is not there any more")


def test_report_out_must_be_html(finished_run, tmp_path):
    _assert_one_line_error(vestim("report", str(finished_run), "--out", str(tmp_path / "r.pdf")), "a report is written as .html")
