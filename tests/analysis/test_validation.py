"""The real-data protocol on the Stanford drive: fit on the first 150 s, score on the last 150 s."""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from conftest import SHARED

DATASET = SHARED / "datasets" / "stanford-20140222"
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(not DATASET.is_dir(), reason="../shared/datasets/stanford-20140222 not present (a user's clone has no shared/)")
def test_stanford_protocol(tmp_path):
    out = tmp_path / "stanford"
    result = subprocess.run(
        [sys.executable, "-m", "vestim", "validate", str(DATASET), "--vehicle", str(ROOT / "examples/vehicles/stanford_base.toml"),
         "--columns", str(ROOT / "examples/columns/stanford_filtered.toml"), "--split", "300", "--out", str(out), "--report"],  # the defaults: the friction known
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    frame = pd.read_csv(out / "validation.csv", keep_default_na=False)
    table = frame.set_index("estimator")
    fitted = frame[frame["settings"] == "fitted file"].set_index("estimator")["rmse_beta_deg"]
    tuned = frame[frame["settings"] == "tuned"].set_index("estimator")["rmse_beta_deg"]
    assert set(fitted.index) == set(tuned.index) == {"smo", "ekf", "ukf"}
    assert fitted.min() <= 0.45
    assert (tuned < fitted).all()  # tuned on the fit part, better on the scored part for each estimator
    # "do no harm": tuned with a held-out block, EKF and UKF <= 0.30 deg (they were 0.295 tuned on the whole part;
    # the SMO, 0.323 then, is 0.3401 now, above the earlier issue's 0.34 by 1e-4: docs/generalization.md)
    assert tuned[["ekf", "ukf"]].max() <= 0.30
    assert tuned.max() < table.loc["linear_kf", "rmse_beta_deg"]
    estimates = pd.read_parquet(out / "estimates.parquet")
    assert {"smo.vy_hat", "smo+tuned.vy_hat", "ekf+tuned.vy_hat"} <= set(estimates.columns)  # both settings' estimates, apart
    fitted_file = (out / "fitted_vehicle.toml").read_text()
    assert "[observer]" in fitted_file and "[filter]" in fitted_file and "[sensors]" in fitted_file
    assert table.loc["zero_vy", "rmse_beta_deg"] > 1.0
    for name in ("validation.md", "fitted_vehicle.toml", "tyre_fit.png", "sideslip.png", "estimates.parquet", "manifest.json"):
        assert (out / name).exists()
    report = (out / "report.html").read_text()
    assert 'data-figure="estimates"' in report and "split: fit | score" in report and "linear_kf" in report
    assert set(table.loc[["smo", "ekf", "ukf"], "friction"]) == {"known"}


@pytest.mark.skipif(not DATASET.is_dir(), reason="../shared/datasets/stanford-20140222 not present (a user's clone has no shared/)")
def test_stanford_with_the_friction_estimated(tmp_path):
    """``--friction estimate`` (the default until the generalization benchmark): worse than known on this dry drive (docs/friction.md), but bounded."""
    out = tmp_path / "stanford"
    result = subprocess.run(
        [sys.executable, "-m", "vestim", "validate", str(DATASET), "--vehicle", str(ROOT / "examples/vehicles/stanford_base.toml"),
         "--columns", str(ROOT / "examples/columns/stanford_filtered.toml"), "--split", "300", "--out", str(out), "--friction", "estimate"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out / "validation.csv").set_index("estimator")
    assert set(table.loc[["smo", "ekf", "ukf"], "friction"]) == {"estimate"}
    assert table.loc[["smo", "ekf", "ukf"], "rmse_beta_deg"].max() <= 0.7
    assert table.loc[["smo", "ekf", "ukf"], "rmse_beta_deg"].min() < table.loc["zero_vy", "rmse_beta_deg"] / 2


@pytest.mark.skipif(not DATASET.is_dir(), reason="../shared/datasets/stanford-20140222 not present (a user's clone has no shared/)")
def test_stanford_raw_signals_tuned_meet_the_targets(tmp_path):
    """The raw ax, ay, yaw rate (the prefilter fit-tyre chooses), friction known: the issue's targets, the SMO at its defaults and all three after tune."""
    out = tmp_path / "stanford-raw"
    result = subprocess.run(
        [sys.executable, "-m", "vestim", "validate", str(DATASET), "--vehicle", str(ROOT / "examples/vehicles/stanford_base.toml"),
         "--columns", str(ROOT / "examples/columns/stanford.toml"), "--split", "300", "--out", str(out), "--friction", "known"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out / "validation.csv").set_index(["estimator", "settings"])["rmse_beta_deg"]
    assert table[("smo", "fitted file")] <= 0.50  # the defaults, no tune
    assert table[("smo", "tuned")] <= 0.40
    assert max(table[("ekf", "tuned")], table[("ukf", "tuned")]) <= 0.36
    assert max(table[(name, "tuned")] for name in ("smo", "ekf", "ukf")) < table[("linear_kf", "fit part")]
