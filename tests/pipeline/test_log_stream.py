"""A log a part at a time: the same estimate, checks and errors as the whole log at once, and no partial output."""

import warnings

import numpy as np
import pandas as pd
import pytest

import vestim.pipeline.sources as sources
from vestim.errors import InputError
from vestim.io.log_checks import CheckSample
from vestim.io.logs import iter_log, read_log
from vestim.jobs.common import offset_tracking
from vestim.jobs.logs import estimate_log_file
from vestim.layout import LOG_REQUIRED
from vestim.physics.params import default_vehicle_text, load_vehicle_file
from vestim.pipeline.log_estimate import estimate
from vestim.pipeline.log_stream import scan_log
from vestim.pipeline.sources import load_log
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

PART = 997  # rows per part: not a divisor of anything, so parts end everywhere


@pytest.fixture(scope="module")
def drive():
    columns = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    frame = pd.DataFrame({name: columns[name] for name in list(LOG_REQUIRED) + ["vx", "vy"]})
    frame.loc[PART - 3 : PART + 5, "ax"] = np.nan  # a hole across the first parts' boundary
    frame.loc[: 2 * PART + 10, "omega_rl"] = np.nan  # a signal missing for its first two parts and more
    frame.loc[5 * PART, "steer"] = np.nan  # a hole on a part's first sample
    return frame


@pytest.fixture()
def small_parts(monkeypatch):
    import vestim.io.readers as readers

    monkeypatch.setattr(sources, "PART_SAMPLES", PART)
    monkeypatch.setattr(readers, "CSV_BLOCK_BYTES", 16 << 10)  # a CSV part is at least a block: about 130 rows here


def _vehicle(tmp_path, extra="", observer=True):
    text = default_vehicle_text()
    if not observer:  # the settings then follow from [sensors], and the noise is checked
        start = text.index("[observer]")
        end = text.find("\n[", start + 1)
        text = text[:start] + (text[end + 1 :] if end >= 0 else "")
    path = tmp_path / "car.toml"
    path.write_text(text + extra)
    return load_vehicle_file(path)


def _write(frame, path):
    if path.suffix == ".parquet":
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False)
    return path


def _assert_same_estimate(path, expected):
    streamed = pd.read_parquet(path)
    assert list(streamed.columns) == list(expected.columns)
    for column in expected.columns:
        if expected[column].dtype.kind == "f":
            assert np.array_equal(streamed[column].to_numpy(), expected[column].to_numpy(), equal_nan=True), column
        else:
            assert list(streamed[column].astype(str)) == list(expected[column].astype(str)), column


@pytest.mark.parametrize("observer", ["smo", "ekf", "ukf"])
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_log_read_a_part_at_a_time_gives_the_whole_logs_estimate(drive, tmp_path, small_parts, observer, suffix):
    vehicle_file = _vehicle(tmp_path)
    log = _write(drive, tmp_path / f"drive{suffix}")
    record = estimate_log_file(log, vehicle_file, tmp_path / "streamed.parquet", observer=observer, friction="estimate", offsets="estimate")
    whole = estimate(load_log(log), vehicle_file.vehicle, vehicle_file.observer_gains, observer=observer, options=vehicle_file.filter_tuning,
                     friction="estimate", offsets=offset_tracking("estimate", vehicle_file))  # fmt: skip
    expected = whole.to_pandas()
    _assert_same_estimate(tmp_path / "streamed.parquet", expected)
    assert record.samples == len(drive) and record.status_counts == {k: int(v) for k, v in expected["status"].astype(str).value_counts().items()}
    for name in ("vx", "vy", "beta"):
        assert record.metrics["rmse"][name] == pytest.approx(whole.metrics["rmse"][name], rel=1e-12)  # summed by part: the last digit may differ
        assert record.metrics["max_abs_error"][name] == whole.metrics["max_abs_error"][name]


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_accelerometers_away_from_the_cg_give_the_whole_logs_estimate(drive, tmp_path, small_parts, suffix):
    vehicle_file = _vehicle(tmp_path, "\n[imu]\nx = 0.8\ny = -0.3\n")
    gappy = drive.copy()
    gappy.loc[PART - 150 : PART + 150, "yaw_rate"] = np.nan  # a gap in the yaw rate across a part's edge: bridged alike
    gappy = gappy.iloc[: 6 * PART + 1]  # a last part of one sample
    log = _write(gappy, tmp_path / f"drive{suffix}")
    estimate_log_file(log, vehicle_file, tmp_path / "streamed.parquet", max_missing=0.5)  # the omega_rl hole is a third of this shorter log
    whole = estimate(load_log(log, vehicle=vehicle_file.vehicle, imu=vehicle_file.imu), vehicle_file.vehicle, vehicle_file.observer_gains, max_missing=0.5)
    _assert_same_estimate(tmp_path / "streamed.parquet", whole.to_pandas())


@pytest.mark.parametrize("observer", ["smo", "ekf"])
def test_a_prefiltered_log_read_a_part_at_a_time_gives_the_whole_logs_estimate(drive, tmp_path, small_parts, observer):
    vehicle_file = _vehicle(tmp_path, "\n[imu]\nx = 0.8\ny = -0.3\n\n[prefilter]\ncutoff = 20.0\n")
    noisy = drive.copy()
    rng = np.random.default_rng(7)
    for name in ("ax", "ay"):
        noisy[name] += rng.normal(0.0, 0.5, len(noisy))
    noisy.loc[3 * PART - 2 : 3 * PART + 2, "ay"] = np.nan  # a hole across an edge: the filter's state skips it alike
    log = _write(noisy, tmp_path / "drive.parquet")
    estimate_log_file(log, vehicle_file, tmp_path / "streamed.parquet", observer=observer, max_missing=0.5)
    loaded = load_log(log, vehicle=vehicle_file.vehicle, imu=vehicle_file.imu, prefilter=vehicle_file.prefilter)
    parts = list(sources.log_parts(log, vehicle=vehicle_file.vehicle, imu=vehicle_file.imu, prefilter=vehicle_file.prefilter))
    for name in ("ax", "ay", "yaw_rate"):
        assert np.array_equal(np.concatenate([part.columns[name] for part in parts]), loaded.columns[name], equal_nan=True), name
    unfiltered = load_log(log, vehicle=vehicle_file.vehicle, imu=vehicle_file.imu)
    assert np.nanstd(np.diff(loaded.columns["ay"])) < 0.1 * np.nanstd(np.diff(unfiltered.columns["ay"]))  # it did filter
    whole = estimate(loaded, vehicle_file.vehicle, vehicle_file.observer_gains, observer=observer, options=vehicle_file.filter_tuning, max_missing=0.5)
    _assert_same_estimate(tmp_path / "streamed.parquet", whole.to_pandas())


def test_accelerometers_away_from_the_cg_are_moved_across_part_edges(drive, tmp_path, small_parts):
    vehicle_file = _vehicle(tmp_path, "\n[imu]\nx = 0.8\ny = -0.3\n")
    log = _write(drive, tmp_path / "drive.csv")
    whole = load_log(log, vehicle=vehicle_file.vehicle, imu=vehicle_file.imu)
    parts = list(sources.log_parts(log, vehicle=vehicle_file.vehicle, imu=vehicle_file.imu))
    assert len(parts) > 10 and all(len(part) == PART for part in parts[:-1])  # the file's blocks re-cut: parts end where the rows do
    at_sensor = read_log(log)
    for name in ("ax", "ay"):
        joined = np.concatenate([part.columns[name] for part in parts])
        assert np.array_equal(joined, whole.columns[name], equal_nan=True), name
        assert not np.allclose(joined, at_sensor.columns[name])  # moved
    bad = drive.copy()
    bad.loc[3 * PART + 5, "t"] = np.nan  # refused by the scan, not by the move to the CG
    with pytest.raises(InputError, match=rf"column 't', row {3 * PART + 6}: time is missing"):
        estimate_log_file(_write(bad, tmp_path / "bad.csv"), vehicle_file, tmp_path / "out.csv")


def test_the_checks_sample_of_the_parts_is_the_whole_logs(drive, tmp_path, monkeypatch):
    import vestim.io.log_checks as log_checks

    monkeypatch.setattr(log_checks, "CHECK_SAMPLES", 1000)  # the stride doubles a few times on this log
    log = _write(drive, tmp_path / "drive.parquet")
    whole = CheckSample.of(read_log(log))
    parts = CheckSample(str(log))
    for part in iter_log(log, rows=PART):
        parts.add(part.columns)
    parts.finish()
    assert parts.stride == whole.stride == 8 and len(parts) == len(whole)
    for name, values in whole.columns.items():
        assert np.allclose(parts.columns[name], values, rtol=1e-12, atol=1e-12, equal_nan=True), name


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_errors_in_a_later_part_name_the_files_row_and_write_nothing(drive, tmp_path, small_parts, suffix):
    vehicle_file = _vehicle(tmp_path)
    late = 3 * PART + 17  # a row of the fourth part
    text = drive.copy()
    text["ay"] = text["ay"].map(repr)  # a text column (Parquet: of type string)
    text.loc[late, "ay"] = "1,5"  # not a number
    out = tmp_path / "out.csv"
    with pytest.raises(InputError, match=rf"column 'ay', row {late + 1}: '1,5' is not a number"):
        estimate_log_file(_write(text, tmp_path / f"text{suffix}"), vehicle_file, out)
    assert not out.exists() and not list(tmp_path.glob(".out.csv*"))
    just_after = drive.copy()
    just_after["ay"] = just_after["ay"].map(repr)
    just_after.loc[PART + 3, "ay"] = "1,5"  # in the rows the fast reader had parsed but not yet handed out
    with pytest.raises(InputError, match=rf"column 'ay', row {PART + 4}: '1,5' is not a number"):
        estimate_log_file(_write(just_after, tmp_path / f"after{suffix}"), vehicle_file, out)
    backwards = drive.copy()
    backwards.loc[2 * PART, "t"] = backwards.loc[2 * PART - 1, "t"]  # the first time of the third part repeats the last of the second
    with pytest.raises(InputError, match=rf"column 't', row {2 * PART + 1}: time .* is not after the previous"):
        estimate_log_file(_write(backwards, tmp_path / f"backwards{suffix}"), vehicle_file, out)
    assert not out.exists()


def test_a_refused_log_leaves_no_file_and_no_folder(drive, tmp_path, small_parts):
    vehicle_file = _vehicle(tmp_path)
    empty = drive.copy()
    empty["ay"] = np.nan
    out = tmp_path / "new" / "folder" / "out.parquet"
    with pytest.raises(InputError, match="column 'ay' has no valid sample"):  # as the whole log says, not the fraction missing
        estimate_log_file(_write(empty, tmp_path / "empty.csv"), vehicle_file, out)
    assert not (tmp_path / "new").exists()


def test_the_scan_counts_what_the_log_misses(drive, tmp_path, small_parts):
    log = _write(drive, tmp_path / "drive.csv")
    scan = scan_log(sources.log_parts(log), str(log))
    assert scan.count == len(drive) and scan.missing["ax"] == 9 and scan.missing["omega_rl"] == 2 * PART + 11 and scan.missing["steer"] == 1
    assert scan.any_missing == 2 * PART + 11 + 1  # the ax hole is inside the omega_rl one
    assert scan.first_valid["omega_rl"] == drive["omega_rl"].iloc[2 * PART + 11]
    assert scan.duration == pytest.approx(drive["t"].iloc[-1] - drive["t"].iloc[0])
    with pytest.raises(InputError, match="no data rows"):
        scan_log(sources.log_parts(_write(drive.iloc[:0], tmp_path / "empty.csv")), "empty")


def test_a_noisy_logs_warning_comes_from_its_first_samples(drive, tmp_path, small_parts):
    noisy = drive.copy()
    noisy["ay"] += np.random.default_rng(3).normal(0.0, 1.0, len(noisy))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate_log_file(_write(noisy, tmp_path / "noisy.csv"), _vehicle(tmp_path, observer=False), tmp_path / "out.csv")
    assert any("noisier than the estimators assume: ay" in str(w.message) for w in caught)


def test_behind_a_prefilter_the_warning_measures_the_noise_in_front_of_it(drive, tmp_path, small_parts):
    from vestim.physics.prefilter import Prefilter

    noisy = drive.copy()
    noisy["ay"] += np.random.default_rng(3).normal(0.0, 1.0, len(noisy))
    vehicle_file = _vehicle(tmp_path, "\n[prefilter]\ncutoff = 10.0\n", observer=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate_log_file(_write(noisy, tmp_path / "noisy.csv"), vehicle_file, tmp_path / "out.csv")
    gain = Prefilter(10.0).noise_gain(1000.0)  # 0.15 at 1 kHz: 1 m/s^2 is 1.5x ESP-typical behind it, not worth a line
    assert gain < 0.3 and not any("noisier" in str(w.message) for w in caught)
    noisy["ay"] += np.random.default_rng(4).normal(0.0, 4.0, len(noisy))  # 4.1 m/s^2: 6x ESP-typical behind it
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate_log_file(_write(noisy, tmp_path / "noisier.csv"), vehicle_file, tmp_path / "out.csv")
    assert any("ay 0.6" in str(w.message) and "behind the prefilter" in str(w.message) for w in caught), [str(w.message) for w in caught]


def test_a_prefilter_refuses_a_log_whose_rate_changes(drive, tmp_path, small_parts):
    burst = drive.iloc[::10].reset_index(drop=True)  # 100 Hz
    start = drive.iloc[:300].copy()  # ... after 0.3 s at 1 kHz
    burst["t"] += start["t"].iloc[-1] + 0.01
    log = _write(pd.concat([start, burst], ignore_index=True), tmp_path / "burst.csv")
    vehicle_file = _vehicle(tmp_path, "\n[prefilter]\ncutoff = 10.0\n")
    with pytest.raises(InputError, match=r"burst.csv: row 301: the sample rate changes from 1000 Hz \(the first samples\) to 100 Hz"):
        estimate_log_file(log, vehicle_file, tmp_path / "out.parquet", max_missing=0.5)
    assert not (tmp_path / "out.parquet").exists()


def test_a_short_log_is_read_once_and_a_long_one_twice(drive, tmp_path, monkeypatch):
    import vestim.pipeline.log_stream as log_stream
    from vestim.estimators import get

    vehicle_file = _vehicle(tmp_path)
    log = _write(drive, tmp_path / "drive.csv")
    opened = []

    def open_parts():
        opened.append(1)
        return sources.log_parts(log, rows=PART)

    estimator = get("smo", "estimator")
    results = {}
    for limit in (len(drive), len(drive) - 1):  # the whole log fits, or one sample too many
        monkeypatch.setattr(log_stream, "REPLAY_SAMPLES", limit)
        opened.clear()
        parts = []
        log_stream.estimate_parts(open_parts, str(log), estimator, vehicle_file.vehicle, vehicle_file.observer_gains, write=parts.append)
        results[len(opened)] = np.concatenate([part.vy for part in parts])
    assert sorted(results) == [1, 2] and np.array_equal(results[1], results[2])
