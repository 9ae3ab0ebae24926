"""`vestim reliability`: the fault and edge-scenario study holds the issue's acceptance."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vestim.analysis.reliability import RECOVERY_LIMIT, cases, recovery_time, run_study
from vestim.errors import InputError

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def study():
    return pd.DataFrame(run_study())


def test_every_case_and_estimator_is_in_the_table(study):
    assert len(study) == 3 * len(cases())
    assert set(study["estimator"]) == {"smo", "ekf", "ukf"}
    assert {"bias-ay", "quantization", "delay", "dropout", "stuck-wheel", "dead-wheel"} <= set(study["case"])


def test_outputs_are_finite_everywhere(study):
    assert study["finite"].all()


def test_edge_scenarios_recover_within_two_seconds(study):
    edge = study[study["kind"] == "edge"]
    assert len(edge) == 18
    assert edge["recovery_time"].notna().all()
    assert (edge["recovery_time"] <= RECOVERY_LIMIT).all(), edge[["case", "estimator", "recovery_time"]]


def test_every_fault_is_recovered_from(study):
    faults = study[study["kind"] == "fault"]
    assert faults["recovery_time"].notna().all(), faults[["case", "estimator", "recovery_time"]]
    assert (faults["recovery_time"] <= RECOVERY_LIMIT).all()


def test_default_noise_on_paper_stays_within_the_limits(study):
    noise = study[study["case"] == "noise"]
    for column in ("rmse_vx_during", "rmse_vy_during", "rmse_vx_after", "rmse_vy_after"):
        assert (noise[column] <= 0.3).all()


def test_recovery_time_is_measured_from_the_window_end():
    t = np.arange(0.0, 10.0, 0.01)
    error = np.where((t >= 3.0) & (t < 6.5), 1.0, 0.0)
    assert recovery_time(t, [error], 5.0) == pytest.approx(1.5)
    assert recovery_time(t, [np.zeros_like(t)], 5.0) == 0.0
    assert recovery_time(t, [np.where(t > 9.0, 1.0, 0.0)], 5.0) is None
    assert recovery_time(t, [np.where(t == t[400], np.nan, 0.0)], 3.0) == pytest.approx(1.01)  # NaN counts as outside


def test_unknown_case_is_an_input_error():
    with pytest.raises(InputError, match="unknown reliability case 'nope'"):
        cases(["nope"])


def test_cli_writes_the_table(tmp_path):
    out = tmp_path / "rel"
    result = subprocess.run([sys.executable, "-m", "vestim", "reliability", "--case", "locked-wheel", "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out / "reliability.csv")
    assert list(table["estimator"]) == ["smo", "ekf", "ukf"]
    assert "`locked-wheel` (edge)" in (out / "reliability.md").read_text()


def test_the_docs_table_lists_every_case():
    text = (ROOT / "docs" / "reliability.md").read_text()
    for case in cases():
        for estimator in ("smo", "ekf", "ukf"):
            assert f"| `{case.name}` ({case.kind}) | {case.window[0]:g}-{case.window[1]:g} | {estimator} |" in text


def test_the_study_with_the_friction_estimated(tmp_path):
    rows = run_study(["dropout", "locked-wheel"], friction="estimate")
    assert {row["friction"] for row in rows} == {"estimate"}
    assert all(row["finite"] for row in rows)
    from vestim.analysis.reliability import to_markdown

    assert "| smo+mu |" in to_markdown(rows)
    with pytest.raises(InputError, match="friction must be one of"):
        run_study(["dropout"], friction="guess")
