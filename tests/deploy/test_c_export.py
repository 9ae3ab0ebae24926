"""The generated C equals the Python estimators: on the paper log, on a CommonRoad log, on hostile input.

The C is compiled at test time with the system compiler (``-std=c99 -O2 -Wall -Wextra
-Wpedantic -Werror``, with and without ``-ffp-contract=off``) and run through ctypes.  It is held
to ``vestim estimate`` run as a user runs it, and to the streaming classes sample by sample.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vestim.deploy.c_export import STATUS_REJECTED, generate_c
from vestim.deploy.naming import NAMED
from vestim.deploy.native import STRICT_FLAGS, NativeEstimator, compile_files
from vestim.estimators import registry
from vestim.estimators.base import Sample
from vestim.estimators.guard import flag_label
from vestim.layout import MEASUREMENT_FIELDS, MEASUREMENT_SIZE, STD_COLUMNS
from vestim.physics import model
from vestim.physics.params import default_vehicle_file, default_vehicle_text, load_vehicle_file
from vestim.physics.uncertainty import UncertaintyModel
from vestim.pipeline.steps import scenario_rows
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")

ROOT = Path(__file__).resolve().parents[2]
COMMONROAD_VEHICLE = ROOT / "examples" / "vehicles" / "commonroad_vehicle2.toml"
OBSERVERS = ("smo", "ekf", "ukf")
#: Without contraction pinned, gcc may fuse a * b + c: the C then agrees to rounding, not to the bit.
CONTRACTING_FLAGS = tuple(flag for flag in STRICT_FLAGS if flag != "-ffp-contract=off") + ("-ffp-contract=fast", "-march=native")


@pytest.fixture(scope="module", params=OBSERVERS)
def native(request):
    estimator = NativeEstimator(generate_c(default_vehicle_file(), request.param))
    yield estimator
    estimator.close()


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory):
    """The paper scenario's ideal sensors at 1 kHz, as a log file, and the default vehicle as a file."""
    columns = run_scenario(SCENARIOS["paper"], dt=1e-4, observer_rate=1000.0, observer=False).columns
    frame = pd.DataFrame(scenario_rows(columns, 1.0), columns=MEASUREMENT_FIELDS)
    frame.insert(0, "t", columns["t"])
    folder = tmp_path_factory.mktemp("paper")
    frame.to_parquet(folder / "paper.parquet")
    (folder / "vehicle.toml").write_text(default_vehicle_text())
    return folder / "paper.parquet", folder / "vehicle.toml", frame


def vestim_estimate(log: Path, vehicle: Path, observer: str) -> pd.DataFrame:
    """`vestim estimate` with the friction known and the estimator's vx throughout: the exported C is the observer told the friction."""
    out = log.with_name(f"{log.stem}_{observer}.parquet")
    command = [sys.executable, "-m", "vestim", "estimate", str(log), "--vehicle", str(vehicle), "--observer", observer, "--out", str(out), "--friction", "known",
               "--safety-net", "off"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return pd.read_parquet(out)


def run_c(estimator: NativeEstimator, frame: pd.DataFrame, nominal_mu: float = 1.0):
    rows = np.column_stack([frame[field] if field in frame else np.full(len(frame), nominal_mu) for field in MEASUREMENT_FIELDS])
    times = frame["t"].to_numpy()
    estimator.init()
    estimates, status, _ = estimator.run(rows, np.concatenate(([0.0], np.diff(times))))
    return estimates, status


def assert_equal_to_estimate(estimates, status, expected: pd.DataFrame):
    for column, name in enumerate(("vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat")):
        np.testing.assert_allclose(estimates[:, column], expected[name], rtol=1e-9, atol=1e-12)
        if name != "beta_hat":  # beta_hat: libm's atan2 in both, not a vestim kernel
            np.testing.assert_array_equal(estimates[:, column], expected[name].to_numpy())  # with -ffp-contract=off: bit for bit
    for column, name in enumerate(STD_COLUMNS, start=4):  # the standard deviations (vestim.estimators.uncertainty)
        np.testing.assert_allclose(estimates[:, column], expected[name], rtol=1e-12, atol=1e-15)
    assert [flag_label(int(code)) for code in status] == list(expected["status"].astype(str))


def test_the_c_compiles_warning_free_with_and_without_contraction(tmp_path):
    for observer in OBSERVERS:
        source = generate_c(default_vehicle_file(), observer)
        for name, text in source.files.items():
            (tmp_path / name).write_text(text)
        for flags in (STRICT_FLAGS, tuple(flag for flag in STRICT_FLAGS if flag != "-ffp-contract=off")):
            compile_files([tmp_path / f"vestim_{observer}.c"], tmp_path / f"{observer}.o", tmp_path, (*flags, "-c"))
        text = source.files[f"vestim_{observer}.c"]
        assert "malloc" not in text and "printf" not in text and "static double " not in text.replace("static double vestim_m", "")


def test_the_paper_log_through_the_c_equals_vestim_estimate(native, paper_log):
    log, vehicle, frame = paper_log
    estimates, status = run_c(native, frame)
    assert_equal_to_estimate(estimates, status, vestim_estimate(log, vehicle, native.name))


@pytest.mark.parametrize("observer", OBSERVERS)
def test_a_commonroad_log_through_the_c_equals_vestim_estimate(observer, tmp_path):
    pytest.importorskip("vehiclemodels", reason="commonroad-vehicle-models is a test dependency")
    sys.path.insert(0, str(ROOT / "tests"))
    import commonroad_drives
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frame = commonroad_drives.DRIVES["double-lane-change"]()
    frame.to_parquet(tmp_path / "drive.parquet")
    vehicle_file = load_vehicle_file(COMMONROAD_VEHICLE)
    estimator = NativeEstimator(generate_c(vehicle_file, observer))
    try:
        estimates, status = run_c(estimator, frame, vehicle_file.vehicle.nominal_mu)
    finally:
        estimator.close()
    assert_equal_to_estimate(estimates, status, vestim_estimate(tmp_path / "drive.parquet", COMMONROAD_VEHICLE, observer))


def test_contracted_builds_agree_to_rounding(paper_log):
    _, _, frame = paper_log
    for observer in OBSERVERS:
        exact, contracted = (NativeEstimator(generate_c(default_vehicle_file(), observer), flags) for flags in (STRICT_FLAGS, CONTRACTING_FLAGS))
        (a, status_a), (b, status_b) = run_c(exact, frame), run_c(contracted, frame)
        np.testing.assert_allclose(b[:, :3], a[:, :3], rtol=1e-9, atol=1e-9)
        assert (status_a == status_b).all()


def hostile_samples(seed: int, count: int = 4000):
    """Sensors of a cornering car with NaN, inf, absurd values and time going backwards mixed in."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(5e-4, 2e-3, count))
    rows = np.zeros((count, MEASUREMENT_SIZE))
    rows[:, :3] = (0.5, 3.0, 0.15) + rng.normal(0.0, 0.2, (count, 3))
    rows[:, 3:7] = 75.0 + rng.normal(0.0, 0.5, (count, 4))
    rows[:, 7] = 0.03
    rows[:, 8:] = 1.0
    bad = rng.choice(count, count // 10, replace=False)
    values = (math.nan, math.inf, -math.inf, 1e308, -1e300, 5e3, 1e-320)
    rows[bad, rng.integers(0, MEASUREMENT_SIZE, bad.size)] = rng.choice(values, bad.size)
    rows[0, 3:7] = 1900.0  # plausible but absurd: a first estimate of 590 m/s, clamped
    rows[count // 2 : count // 2 + 50, 3:7] = 1999.0
    backwards = rng.choice(np.arange(1, count), 40, replace=False)
    times[backwards] = times[backwards - 1] - rng.choice((0.0, 1e-3), backwards.size)
    times[rng.choice(np.arange(1, count), 6, replace=False)] = rng.choice((math.nan, math.inf), 6)  # a time that is not a number
    return times, rows


def python_streaming(estimator, times, rows):
    """The Python streaming class over the samples: estimate and status label per sample (``rejected`` for an error)."""
    estimates, labels = [], []
    for t, row in zip(times, rows):
        try:
            estimate = estimator.step(Sample(float(t), *map(float, row)))
        except ValueError:
            estimates.append((math.nan,) * 3)
            labels.append("rejected")
            continue
        estimates.append((estimate.vx, estimate.vy, estimate.yaw_rate))
        labels.append(estimate.status)
    return np.array(estimates), labels


@pytest.mark.parametrize("seed", (1, 2))
def test_hostile_input_gives_the_same_status_and_estimates_as_python(native, seed):
    times, rows = hostile_samples(seed)
    spec = registry.get(native.name)
    expected, labels = python_streaming(spec.streaming(default_vehicle_file().vehicle, spec.defaults), times, rows)
    # the C's dt: since the previous accepted sample, as the Python class computes it from the times
    dts, accepted_time = np.zeros(times.size), math.nan
    for k, t in enumerate(times):
        dts[k] = 0.0 if math.isnan(accepted_time) else t - accepted_time  # NaN or inf where t is
        if labels[k] != "rejected":
            accepted_time = t
    native.init()
    estimates, status, _ = native.run(rows, dts)
    assert [("rejected" if code == STATUS_REJECTED else flag_label(int(code))) for code in status] == labels
    assert {"ok", "skipped", "rejected", "clamped"} <= set(labels)
    used = np.array([label != "rejected" for label in labels])
    np.testing.assert_allclose(estimates[used, :3], expected[used], rtol=1e-9, atol=1e-9)
    assert np.isfinite(estimates[:, :3]).all()


def test_the_parameter_names_cover_every_entry_once():
    sizes = {"vehicle": model.VEHICLE_SIZE, "tyre": model.TYRE_SIZE, "gains": 5, "uncertainty": len(UncertaintyModel().kernel_array())}
    for member, blocks in NAMED.items():
        covered = sorted(first + offset for _, first, count, _ in blocks for offset in range(count))
        assert covered == list(range(sizes[member])), member
    for observer in OBSERVERS:
        names = [parameter.name for parameter in generate_c(default_vehicle_file(), observer).parameters]
        assert len(names) == len(set(names)) and "vehicle.mass" in names


def test_parameters_come_from_the_vehicle_file(tmp_path):
    text = default_vehicle_text().replace("mass = 1500.0   ", "mass = 1234.5   ")
    assert text != default_vehicle_text()
    (tmp_path / "car.toml").write_text(text)
    source = generate_c(load_vehicle_file(tmp_path / "car.toml"), "smo")
    assert next(p.value for p in source.parameters if p.name == "vehicle.mass") == 1234.5
    assert ".vehicle = {1234.5," in source.files["vestim_smo.c"]
    (tmp_path / "calibrated.toml").write_text(text + "\n[uncertainty]\nscale_vy = 1.75\n")
    calibrated = generate_c(load_vehicle_file(tmp_path / "calibrated.toml"), "ekf")
    assert next(p.value for p in calibrated.parameters if p.name == "uncertainty.scale_vy") == 1.75  # the calibrated scale, an FMU parameter


def cli(*arguments, cwd=None):
    return subprocess.run([sys.executable, "-m", "vestim", *arguments], capture_output=True, text=True, cwd=cwd)


def test_export_c_writes_the_folder_and_refuses_bad_input(tmp_path):
    result = cli("export", "c", "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert sorted(path.name for path in (tmp_path / "out").iterdir()) == ["README.md", "vestim_smo.c", "vestim_smo.h"]
    import os

    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "out").stat().st_mode & 0o777 == 0o777 & ~umask  # the usual mode, not the staging folder's 0700
    bad = tmp_path / "bad.toml"
    bad.write_text(default_vehicle_text().replace("mass = 1500.0   ", "mass = -1.0   "))
    imu = tmp_path / "imu.toml"
    imu.write_text(default_vehicle_text() + "\n[imu]\nx = 0.3\n")
    prefiltered = tmp_path / "prefiltered.toml"
    prefiltered.write_text(default_vehicle_text() + "\n[prefilter]\ncutoff = 10.0\n")
    for arguments in (("--vehicle", str(bad)), ("--vehicle", str(imu)), ("--vehicle", str(prefiltered)), ("--observer", "linear-kf"), ("--vehicle", str(tmp_path / "none.toml"))):
        result = cli("export", "c", *arguments, "--out", str(tmp_path / "refused"))
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith("vestim: error:"), result.stderr
        assert not (tmp_path / "refused").exists()
        assert [path.name for path in tmp_path.iterdir() if path.name.startswith(".refused")] == []


def test_export_fmu_writes_a_valid_fmu_and_refuses_bad_input(tmp_path):
    validation = pytest.importorskip("fmpy.validation", reason="the FMU export needs FMPy (pip install 'vestim[fmu]')")
    result = cli("export", "fmu", "--observer", "ekf", "--step", "0.01", "--out", str(tmp_path / "ekf.fmu"))
    assert result.returncode == 0, result.stderr
    assert validation.validate_fmu(str(tmp_path / "ekf.fmu")) == []
    result = cli("export", "fmu", "--fmi", "3", "--out", str(tmp_path / "smo3.fmu"))
    assert result.returncode == 0 and "FMI 3.0" in result.stdout, result.stderr
    assert validation.validate_fmu(str(tmp_path / "smo3.fmu")) == []
    (tmp_path / "smo3.fmu").unlink()
    imu = tmp_path / "imu.toml"
    imu.write_text(default_vehicle_text() + "\n[imu]\nx = 0.3\n")
    for arguments in (("--step", "0"), ("--step", "nan"), ("--vehicle", str(imu)), ("--observer", "zero-vy"), ("--fmi", "1")):
        result = cli("export", "fmu", *arguments, "--out", str(tmp_path / "refused.fmu"))
        assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert sorted(path.name for path in tmp_path.iterdir()) == ["ekf.fmu", "imu.toml"]


def test_the_example_main_of_docs_deploy_compiles_and_equals_vestim_estimate(paper_log, tmp_path):
    text = (ROOT / "docs" / "deploy.md").read_text()
    example = text.split("<!-- example-main -->\n```c\n", 1)[1].split("```", 1)[0]
    assert len(example.splitlines()) <= 40
    source = generate_c(default_vehicle_file(), "smo")
    for name, content in source.files.items():
        (tmp_path / name).write_text(content)
    (tmp_path / "example.c").write_text(example)
    compile_files([tmp_path / "example.c", tmp_path / "vestim_smo.c"], tmp_path / "estimate", tmp_path)
    log, vehicle, frame = paper_log
    sensors = frame[["t", "ax", "ay", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer"]]
    sensors.to_csv(tmp_path / "drive.csv", index=False, float_format="%.17g")
    run = subprocess.run([str(tmp_path / "estimate"), str(tmp_path / "drive.csv")], capture_output=True, text=True, check=True)
    (tmp_path / "out.csv").write_text(run.stdout)
    printed = pd.read_csv(tmp_path / "out.csv")  # %.17g and pandas' parser: every double back exactly
    expected = vestim_estimate(tmp_path / "drive.csv", vehicle, "smo")  # no friction columns: the nominal 1.0, as the example
    assert len(printed) == len(expected)
    for name in ("vx_hat", "vy_hat", "yaw_rate_hat"):
        np.testing.assert_array_equal(printed[name].to_numpy(), expected[name].to_numpy())
    assert (printed["status"] == 0).all()


#: The log rates the C and the FMU are held to `vestim estimate` at [Hz].
LOG_RATES = (50.0, 100.0, 200.0, 1000.0)
#: The first seconds of the CommonRoad drive those logs hold (the lane change starts at 1 s).
RATE_LOG_SECONDS = 3.0


@pytest.fixture(scope="module")
def commonroad_sensors():
    """The CommonRoad double lane change at 1 kHz, sensors only (no mu_* columns: the friction is not measured)."""
    pytest.importorskip("vehiclemodels", reason="commonroad-vehicle-models is a test dependency")
    sys.path.insert(0, str(ROOT / "tests"))
    import commonroad_drives
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frame = commonroad_drives.DRIVES["double-lane-change"]()
    return frame[frame["t"] <= RATE_LOG_SECONDS].drop(columns=["vx", "vy"])


def log_at_rate(frame: pd.DataFrame, rate: float, folder: Path):
    """Every (1 kHz / rate)-th sample of ``frame``, and the Parquet log of them in ``folder``."""
    import commonroad_drives

    log = frame.iloc[:: int(round(commonroad_drives.LOG_RATE / rate))].reset_index(drop=True)
    log.to_parquet(folder / "drive.parquet")
    return log, folder / "drive.parquet"


def estimate_in_process(log_path: Path, observer: str) -> pd.DataFrame:
    """`vestim estimate LOG --vehicle <CommonRoad vehicle> --observer OBSERVER --friction known --offsets off --safety-net off`, run in this process."""
    from vestim.cli.main import main

    out = log_path.with_name(f"{log_path.stem}_{observer}.parquet")
    main(["estimate", str(log_path), "--vehicle", str(COMMONROAD_VEHICLE), "--observer", observer, "--out", str(out),
          "--friction", "known", "--offsets", "off", "--safety-net", "off"])
    return pd.read_parquet(out)


def header_nominal_mu(source) -> float:
    """The ``VESTIM_<NAME>_NOMINAL_MU`` of the generated header: what the C's caller passes as the friction it does not measure."""
    prefix = f"#define VESTIM_{source.name.upper()}_NOMINAL_MU "
    line = next(line for line in source.files[f"vestim_{source.name}.h"].splitlines() if line.startswith(prefix))
    return float(line.removeprefix(prefix))


@pytest.mark.parametrize("observer", OBSERVERS)
def test_a_log_without_friction_at_each_rate_through_the_c_equals_vestim_estimate(commonroad_sensors, observer, tmp_path):
    """One compiled C (it takes each sample's dt) against `vestim estimate` on the log at every rate of LOG_RATES."""
    source = generate_c(load_vehicle_file(COMMONROAD_VEHICLE), observer)
    assert header_nominal_mu(source) == load_vehicle_file(COMMONROAD_VEHICLE).vehicle.nominal_mu != 1.0
    estimator = NativeEstimator(source)
    try:
        for rate in LOG_RATES:
            folder = tmp_path / f"{rate:g}-hz"
            folder.mkdir()
            log, log_path = log_at_rate(commonroad_sensors, rate, folder)
            estimates, status = run_c(estimator, log, header_nominal_mu(source))
            assert_equal_to_estimate(estimates, status, estimate_in_process(log_path, observer))
    finally:
        estimator.close()


@pytest.mark.parametrize("rate", LOG_RATES)
@pytest.mark.parametrize("observer", OBSERVERS)
def test_a_log_without_friction_at_each_rate_through_the_fmu_equals_vestim_estimate(commonroad_sensors, observer, rate, tmp_path):
    """The FMU's friction inputs left at their start values, as a tool chain without friction signals leaves them."""
    pytest.importorskip("fmpy", reason="the FMU export needs FMPy (pip install 'vestim[fmu]')")
    from fmu_instances import instantiated

    from vestim.jobs.export import export_fmu

    log, log_path = log_at_rate(commonroad_sensors, rate, tmp_path)
    export_fmu(COMMONROAD_VEHICLE, observer, tmp_path / "observer.fmu", 1.0 / rate)
    sensors = [field for field in MEASUREMENT_FIELDS if field in log]
    times, rows = log["t"].to_numpy(), log[sensors].to_numpy()
    estimates, status = [], []
    with instantiated(tmp_path / "observer.fmu", tmp_path / "unzipped") as (instance, references):
        outputs = [references[name] for name in ("vx_hat", "vy_hat", "yaw_rate_hat", "beta_hat", *STD_COLUMNS)]
        for k, t in enumerate(times):
            instance.setReal([references[field] for field in sensors], list(rows[k]))
            instance.doStep(t, (times[k + 1] if k + 1 < len(times) else t + 1.0 / rate) - t)
            estimates.append(instance.getReal(outputs))
            status.append(instance.getInteger([references["status"]])[0])
    assert_equal_to_estimate(np.array(estimates), np.array(status), estimate_in_process(log_path, observer))
