"""Sensor fault models: each fault does what it says, seeded and reproducible."""

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.simulation.sensors import ESP_NOISE, SensorModel, esp, load_sensors

T = np.arange(0.0, 10.0, 0.001)
CLEAN = {"t": T, "ax": np.sin(T), "ay": np.cos(T), "yaw_rate": 0.1 * np.sin(2 * T), "steer": 0.01 * T, **{f"omega_{w}": 80.0 + T for w in ("fl", "fr", "rl", "rr")}}


def test_esp_levels_and_seed():
    first, second = esp().apply(CLEAN), esp().apply(CLEAN)
    assert np.array_equal(first["ay"], second["ay"])
    assert not np.array_equal(esp(seed=1).apply(CLEAN)["ay"], first["ay"])
    for channel, sigma in ESP_NOISE.items():
        assert np.std(first[channel] - CLEAN[channel]) == pytest.approx(sigma, rel=0.03)


def test_each_fault():
    model = SensorModel(
        bias={"ax": 0.3},
        quantization={"steer": 0.005},
        delay={"yaw_rate": 0.05},
        dropouts=((2.0, 2.5, ("ay",)), (7.0, 7.1, None)),
        stuck={"omega_rl": 3.0},
        dead={"omega_fl": 6.0},
    )
    out = model.apply(CLEAN)
    assert np.allclose(out["ax"][(T < 2.0) | (T >= 2.5)][:100] - CLEAN["ax"][:100], 0.3)
    assert np.allclose(out["steer"] / 0.005, np.round(out["steer"] / 0.005), equal_nan=True)
    delayed = np.interp(T - 0.05, T, CLEAN["yaw_rate"])
    kept = np.isfinite(out["yaw_rate"])
    assert np.allclose(out["yaw_rate"][kept], delayed[kept]) and kept[:100].all()
    assert np.isnan(out["ay"][(T >= 2.0) & (T < 2.5)]).all() and np.isfinite(out["ay"][T < 2.0]).all()
    assert np.isnan(out["ax"][(T >= 7.0) & (T < 7.1)]).all() and np.isnan(out["omega_rr"][(T >= 7.0) & (T < 7.1)]).all()
    frozen = out["omega_rl"][T >= 3.0]
    assert np.all(frozen[np.isfinite(frozen)] == frozen[0])
    assert np.all(out["omega_fl"][T >= 6.0] == 0.0)
    assert out["t"] is CLEAN["t"]


def test_sensor_files(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text('seed = 4\n[noise]\nax = 0.2\n[bias]\nay = -0.1\n[[dropout]]\nstart = 1.0\nend = 2.0\nchannels = ["yaw_rate"]\n[dead]\nomega_rr = 5.0\n')
    model = load_sensors(path)
    assert model.seed == 4 and model.noise == {"ax": 0.2} and model.dropouts == ((1.0, 2.0, ("yaw_rate",)),)
    for text, message in (
        ("[noise]\nspeed = 1\n", "unknown channel"),
        ("[noise]\nax = -1\n", ">= 0"),
        ("[[dropout]]\nstart = 2.0\nend = 1.0\n", "end must be after start"),
        ("[[dropout]]\nstart = 2.0\n", "needs start and end"),
        ("[wobble]\nax = 1\n", "unknown table or key 'wobble'"),
        ("seed = -3\n", "seed"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(InputError, match=message):
            load_sensors(bad)
    assert load_sensors("esp").name == "esp"


def test_a_faulty_scenario_comparison_stays_finite(tmp_path):
    import subprocess
    import sys

    faults = tmp_path / "faults.toml"
    faults.write_text('[noise]\nax = 0.1\n[bias]\nay = 0.2\n[[dropout]]\nstart = 5.0\nend = 5.5\n[stuck]\nomega_rl = 9.0\n')
    out = tmp_path / "cmp"
    result = subprocess.run([sys.executable, "-m", "vestim", "compare", "paper", "--sensors", str(faults), "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    import pandas as pd

    table = pd.read_csv(out / "comparison.csv").set_index("estimator")
    assert np.isfinite(table.loc[["smo", "ekf", "ukf"], ["rmse_vx", "rmse_vy"]].to_numpy()).all()
