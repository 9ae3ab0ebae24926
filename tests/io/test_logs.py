"""Reading logs: formats, column maps, units and signs, and the input checks."""

import math

import numpy as np
import pandas as pd
import pytest
from conftest import SHARED

from vestim.errors import InputError
from vestim.io.columns import load_column_map
from vestim.io.logs import read_log
from vestim.layout import LOG_REQUIRED
from vestim.pipeline.sources import load_log
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[2] / "examples" / "columns"


@pytest.fixture(scope="module")
def drive():
    """A simulated drive (paper-mu inputs, 1 kHz rows) as our schema plus reference."""
    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    keep = list(LOG_REQUIRED) + ["mu_fl", "mu_fr", "mu_rl", "mu_rr", "vx", "vy"]
    return pd.DataFrame({name: columns[name] for name in keep})


def test_csv_and_parquet_read_the_same(drive, tmp_path):
    drive.to_csv(tmp_path / "drive.csv", index=False)
    drive.to_parquet(tmp_path / "drive.parquet", index=False)
    a = read_log(tmp_path / "drive.csv")
    b = read_log(tmp_path / "drive.parquet")
    for name in drive.columns:
        assert np.allclose(a.columns[name], drive[name], rtol=1e-15, atol=0)
        assert np.array_equal(b.columns[name], drive[name].to_numpy())
    assert a.has_reference and len(a) == len(drive)


def can_layout(drive):
    """Our SI drive in the CAN-style layout of examples/columns/can.toml (SAE signs, km/h, g, deg)."""
    radius = 0.31
    return pd.DataFrame(
        {
            "Timestamp": drive["t"] * 1000.0,
            "LongAccel": drive["ax"],
            "LatAccel": -drive["ay"] / 9.80665,
            "YawRate": -np.rad2deg(drive["yaw_rate"]),
            "SteeringWheelAngle": -np.rad2deg(drive["steer"]) * 15.8,
            **{f"WhlSpd{w.upper()}": drive[f"omega_{w}"] * radius * 3.6 for w in ("fl", "fr", "rl", "rr")},
            "RefVelX": drive["vx"] * 3.6,
            "Unrelated": "text",
        }
    )


def test_can_layout_through_the_column_map(drive, tmp_path, vehicle):
    path = tmp_path / "can.csv"
    can_layout(drive).to_csv(path, index=False)
    log = load_log(path, load_column_map(EXAMPLES / "can.toml"), vehicle=vehicle)
    for name in LOG_REQUIRED + ("vx",):
        assert np.allclose(log.columns[name], drive[name], rtol=1e-12, atol=1e-12), name
    assert "vy" not in log.columns and "mu_fl" not in log.columns


def test_mf4_channels_on_different_rasters_are_resampled(drive, tmp_path):
    asammdf = pytest.importorskip("asammdf")
    mdf = asammdf.MDF(version="4.10")
    t = drive["t"].to_numpy()
    signals = []
    for name in LOG_REQUIRED[1:]:
        stride = 1 if name.startswith("omega") else 10  # wheel speeds at 1 kHz, the rest at 100 Hz
        signals.append(asammdf.Signal(samples=drive[name].to_numpy()[::stride], timestamps=t[::stride], name=name))
    mdf.append(signals)
    path = tmp_path / "drive.mf4"
    mdf.save(path, overwrite=True)
    log = read_log(path)
    assert len(log) == len(drive)  # the fastest channel's time base
    assert np.allclose(log.columns["t"], t)
    assert np.allclose(log.columns["omega_fl"], drive["omega_fl"])
    slow = np.interp(t, t[::10], drive["ay"].to_numpy()[::10])
    assert np.allclose(log.columns["ay"], slow, atol=1e-9)


def test_folder_of_signal_files(tmp_path, drive):
    for name in LOG_REQUIRED:
        np.savetxt(tmp_path / f"{name}.txt", drive[name].to_numpy())
    log = read_log(tmp_path)
    assert np.allclose(log.columns["yaw_rate"], drive["yaw_rate"])


@pytest.mark.skipif(not (SHARED / "datasets" / "stanford-20140222").is_dir(), reason="../shared/datasets/stanford-20140222 not present")
def test_stanford_drive_through_its_column_map(vehicle):
    log = load_log(SHARED / "datasets" / "stanford-20140222", load_column_map(EXAMPLES / "stanford.toml"), vehicle=vehicle)
    assert len(log) == 30000
    assert np.all(np.isfinite(log.columns["omega_rl"]))
    # free rolling: the rear wheels roll at (vx -/+ r b/2) / R, never using vy
    expected = (log.columns["vx"] - log.columns["yaw_rate"] * vehicle.track_rear / 2) / vehicle.wheel_radius
    assert np.allclose(log.columns["omega_rl"], expected)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[columns.speed]\nname = 'v'\n", "unknown signal 'speed'"),
        ("[columns.ax]\nname = 'a'\nunit = 'furlong'\n", "unknown unit 'furlong'"),
        ("[columns.ax]\nname = 'a'\nunit = 'deg'\n", "is a angle, not a acceleration"),
        ("[columns.ax]\nname = 'a'\nsign = 2\n", "sign must be 1 or -1"),
        ("[columns.ax]\nname = 'a'\nsteering_ratio = 15\n", "steer only"),
        ("[columns.ax]\nunit = 'g'\n", "'name' must be"),
        ("[columns.ax]\nname = 'a'\ncolour = 1\n", "unknown key 'colour'"),
        ("[columns.ax]\nsynthesize = 'free-rolling'\n", "wheel speeds only"),
        ("[mapping]\n", "unknown table or key 'mapping'"),
        ("[columns\n", "not valid TOML"),
    ],
)
def test_bad_column_maps(tmp_path, text, message):
    path = tmp_path / "map.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as caught:
        load_column_map(path)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)


def test_unit_conversions_are_exact(tmp_path):
    frame = pd.DataFrame({"time": [0.0, 1.0], "a": [1.0, 2.0], "r": [90.0, 180.0], "w": [60.0, 120.0], "d": [15.8, 31.6]})
    for name in LOG_REQUIRED:
        frame[name] = 0.0 if name not in ("t",) else [0.0, 1.0]
    path = tmp_path / "units.csv"
    frame.drop(columns=["t", "ax", "yaw_rate", "omega_fl", "steer"]).to_csv(path, index=False)
    mapping = tmp_path / "map.toml"
    mapping.write_text(
        "[columns.t]\nname='time'\nunit='s'\n[columns.ax]\nname='a'\nunit='g'\n[columns.yaw_rate]\nname='r'\nunit='deg/s'\nscale=0.01\n"
        "[columns.omega_fl]\nname='w'\nunit='rpm'\n[columns.steer]\nname='d'\nunit='deg'\nsteering_ratio=15.8\nsign=-1\n"
    )
    log = read_log(path, load_column_map(mapping))
    assert log.columns["ax"] == pytest.approx([9.80665, 19.6133])
    assert log.columns["yaw_rate"] == pytest.approx([math.pi / 200, math.pi / 100])
    assert log.columns["omega_fl"] == pytest.approx([2 * math.pi, 4 * math.pi])
    assert log.columns["steer"] == pytest.approx([-math.pi / 180, -math.pi / 90])


def test_a_csv_read_in_many_blocks_equals_the_whole_file(drive, tmp_path, monkeypatch):
    """Streamed in small blocks into arrays sized from the first block, which here underestimates the rows (long rows first): they grow."""
    import vestim.io.readers as readers

    frame = drive.iloc[:3000].copy()
    frame.iloc[200:, 1:] = frame.iloc[200:, 1:].round(0)  # short rows after the first block: more rows than its rows per byte say
    frame.to_csv(tmp_path / "drive.csv", index=False)
    whole = read_log(tmp_path / "drive.csv")
    monkeypatch.setattr(readers, "CSV_BLOCK_BYTES", 16 << 10)
    streamed = read_log(tmp_path / "drive.csv")
    for name in frame.columns:
        assert np.array_equal(streamed.columns[name], whole.columns[name]), name
        assert np.allclose(streamed.columns[name], frame[name], rtol=1e-15, atol=0)
    assert len(streamed) == len(frame)
