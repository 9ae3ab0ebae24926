"""The standard deviations of every estimate: the sideslip's propagation, the Kalman filters' own covariance, the error model's parts, the calibration and the status they set."""

import math

import numpy as np
import pandas as pd
import pytest
from conftest import run_cli

from vestim.analysis.calibration import Z_95, conformal_scale
from vestim.errors import InputError, ParameterError
from vestim.estimators.ekf import ExtendedKalmanFilter, run_ekf
from vestim.estimators.base import Sample
from vestim.estimators.uncertainty import LOW_CONFIDENCE, sideslip_std
from vestim.layout import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, STD_BETA, STD_COLUMNS, STD_VX, STD_VY, STD_YAW_RATE
from vestim.physics.params import default_vehicle_text, load_vehicle_file, vehicle_from_dict
from vestim.physics.uncertainty import DEFAULT_UNCERTAINTY, UncertaintyModel
from vestim.physics.vehicle_writer import vehicle_file_to_toml
from vestim.pipeline.log_estimate import estimate
from vestim.pipeline.rows import measurement_rows


def test_sideslip_std_is_the_propagation_through_atan2():
    rng = np.random.default_rng(5)
    for _ in range(20):
        vx, vy = rng.uniform(3.0, 40.0), rng.uniform(-3.0, 3.0)
        vx_std, vy_std = rng.uniform(0.01, 0.5), rng.uniform(0.01, 0.3)
        step = 1e-6
        d_vx = (math.atan2(vy, vx + step) - math.atan2(vy, vx - step)) / (2 * step)
        d_vy = (math.atan2(vy + step, vx) - math.atan2(vy - step, vx)) / (2 * step)
        assert math.isclose(sideslip_std(vx, vy, vx_std, vy_std), math.hypot(d_vx * vx_std, d_vy * vy_std), rel_tol=1e-6)
    assert sideslip_std(0.0, 0.0, 0.1, 0.1) == math.pi  # a car at rest: the sideslip says nothing


def test_the_kalman_filters_own_part_is_their_covariance(paper_log, vehicle):
    """Without the error model's parts, an EKF's vx_std, vy_std, yaw_rate_std are sqrt(diag P) of the streaming filter at the same sample."""
    rows = measurement_rows({name: paper_log[name].to_numpy() for name in paper_log.columns})[0][:400]
    times = paper_log["t"].to_numpy()[:400]
    batch = run_ekf(vehicle, times, rows)
    ekf = ExtendedKalmanFilter(vehicle)
    for k in range(times.size):
        row = rows[k]
        ekf.step(Sample(times[k], row[M_AX], row[M_AY], row[M_YAW_RATE], *row[M_OMEGA : M_OMEGA + 4], row[M_STEER], *row[M_MU : M_MU + 4]))
    own = np.sqrt(np.diag(ekf.covariance))
    model = DEFAULT_UNCERTAINTY
    expected_r = math.hypot(own[2], model.yaw_rate_floor)
    assert math.isclose(batch.std[-1, STD_YAW_RATE], expected_r, rel_tol=1e-9)
    assert batch.std[-1, STD_VX] >= own[0] and batch.std[-1, STD_VY] >= own[1]


@pytest.mark.parametrize("name", ["smo", "ekf"])
def test_streaming_gives_the_batch_intervals(paper_log, vehicle, name):
    from vestim.estimators import get

    rows = measurement_rows({column: paper_log[column].to_numpy() for column in paper_log.columns})[0][:1500]
    times = paper_log["t"].to_numpy()[:1500]
    estimator = get(name, "estimator")
    batch = estimator.batch(vehicle, times, rows)
    streaming = estimator.streaming(vehicle)
    for k in range(times.size):
        row = rows[k]
        state = streaming.step(Sample(times[k], row[M_AX], row[M_AY], row[M_YAW_RATE], *row[M_OMEGA : M_OMEGA + 4], row[M_STEER], *row[M_MU : M_MU + 4]))
        assert (state.vx_std, state.vy_std, state.yaw_rate_std, state.beta_std) == tuple(batch.std[k])


def _drive(paper_log):
    return paper_log.drop(columns=["mu_fl", "mu_fr", "mu_rl", "mu_rr"])


def test_scales_multiply_and_parts_add(paper_log, vehicle):
    drive = _drive(paper_log).iloc[:6000]
    base = estimate(drive, vehicle, safety_net="off").result
    scaled = estimate(drive, vehicle, safety_net="off", uncertainty=DEFAULT_UNCERTAINTY.replace(scale_vx=2.0, scale_vy=3.0, scale_yaw_rate=0.5)).result
    assert np.allclose(scaled.std[:, STD_VX], 2.0 * base.std[:, STD_VX]) and np.allclose(scaled.std[:, STD_VY], 3.0 * base.std[:, STD_VY])
    assert np.allclose(scaled.std[:, STD_YAW_RATE], 0.5 * base.std[:, STD_YAW_RATE])
    rougher = estimate(drive, vehicle, safety_net="off", uncertainty=DEFAULT_UNCERTAINTY.replace(stiffness=0.4, cg=0.2, wheel_radius=0.02)).result
    assert (rougher.std[:, STD_VY] >= base.std[:, STD_VY]).all() and (rougher.std[:, STD_VX] > base.std[:, STD_VX]).all()
    turning = np.abs(drive["yaw_rate"].to_numpy()) > 0.1
    assert (rougher.std[turning, STD_VY] > 1.5 * base.std[turning, STD_VY]).all()  # the file's CG and stiffness matter in a turn
    frame = base.to_pandas()
    assert list(frame.columns[5:9]) == list(STD_COLUMNS) and base.to_arrow().column_names == list(frame.columns)


def test_the_safety_net_widens_vy_by_what_it_moves(paper_log, vehicle):
    drive = _drive(paper_log).iloc[:6000]
    alone = estimate(drive, vehicle, safety_net="off").result
    netted = estimate(drive, vehicle).result
    moved = (1.0 - netted.vy_weight) * alone.vy
    assert np.allclose(netted.std[:, STD_VY], np.hypot(alone.std[:, STD_VY], moved))
    assert np.allclose(netted.std[:, STD_BETA], [sideslip_std(*values) for values in zip(netted.vx, netted.vy, netted.std[:, STD_VX], netted.std[:, STD_VY])])


def test_the_defaults_cover_the_paper_drive(paper_log, vehicle):
    """The observer's model is the truth's here: the 95% interval covers 80-99.5% of the errors (docs/uncertainty.md)."""
    result = estimate(_drive(paper_log), vehicle).result
    late = paper_log["t"].to_numpy() >= 2.0
    covered = {}
    for column, state in ((STD_VX, "vx"), (STD_VY, "vy")):
        error = np.abs(getattr(result, state) - paper_log[state].to_numpy())[late]
        covered[state] = np.mean(error <= Z_95 * result.std[late, column])
    assert 0.80 <= covered["vy"] <= 0.995  # the band for the defaults
    assert covered["vx"] >= 0.80  # (wider: the defaults allow the rolling radius 1%, exact in a simulation)


def test_uncertainty_table_is_validated_and_written_back(tmp_path):
    import tomllib

    data = tomllib.loads(default_vehicle_text())
    with pytest.raises(ParameterError, match="uncertainty.cg"):
        vehicle_from_dict({**data, "uncertainty": {"cg": 0.0}}, "car.toml")
    with pytest.raises(ParameterError, match="uncertainty"):
        vehicle_from_dict({**data, "uncertainty": {"stifness": 0.1}}, "car.toml")
    loaded = vehicle_from_dict({**data, "uncertainty": {"cg": 0.1, "scale_vy": 1.7}}, "car.toml")
    assert loaded.uncertainty == UncertaintyModel(cg=0.1, scale_vy=1.7)
    path = tmp_path / "again.toml"
    path.write_text(vehicle_file_to_toml(loaded))
    assert load_vehicle_file(path).uncertainty == loaded.uncertainty
    with pytest.raises(ParameterError, match="uncertainty.scale_vx"):
        UncertaintyModel(scale_vx=-1.0)


def test_conformal_scale_finds_the_factor_of_a_known_error():
    rng = np.random.default_rng(11)
    times = np.arange(0.0, 200.0, 0.01)
    errors = rng.normal(0.0, 0.3, times.size)
    factor, blocks = conformal_scale(times, errors, np.full(times.size, 0.1))  # told 0.1, is 0.3
    assert blocks == 20 and 2.9 < factor < 3.5
    honest, _ = conformal_scale(times, errors, np.full(times.size, 0.3))
    assert 0.97 < honest < 1.15
    with pytest.raises(InputError, match="at least 5"):
        conformal_scale(times[:3000], errors[:3000], np.full(3000, 0.3))


def test_calibration_and_threshold_from_the_cli(capsys, tmp_path, paper_log):
    vehicle = tmp_path / "car.toml"
    vehicle.write_text(default_vehicle_text())
    log = tmp_path / "drive.csv"
    drive = _drive(paper_log).iloc[::10]
    drive.to_csv(log, index=False)
    code, out, err = run_cli(capsys, "calibrate-uncertainty", log, "--vehicle", vehicle, "--out", tmp_path / "calibrated.toml")
    assert code == 2 and "at least 5" in err and not (tmp_path / "calibrated.toml").exists()  # a 10 s drive: two blocks
    long = pd.concat([drive.assign(t=drive["t"] + shift) for shift in np.arange(6) * (drive["t"].iloc[-1] + 0.01)], ignore_index=True)
    long.to_csv(log, index=False)
    code, out, err = run_cli(capsys, "calibrate-uncertainty", log, "--vehicle", vehicle, "--out", tmp_path / "calibrated.toml")
    assert code == 0, err
    calibrated = load_vehicle_file(tmp_path / "calibrated.toml").uncertainty
    assert calibrated.scale_vy != 1.0 and "scale_vy 1 ->" in out
    code, out, err = run_cli(capsys, "calibrate-uncertainty", log, "--vehicle", vehicle, "--out", tmp_path / "early.toml", "--until", "-1")
    assert code == 2 and "no sample before --until" in err and not (tmp_path / "early.toml").exists()
    bare = tmp_path / "bare.csv"
    drive.drop(columns=["vx", "vy"]).to_csv(bare, index=False)
    code, out, err = run_cli(capsys, "calibrate-uncertainty", bare, "--vehicle", vehicle, "--out", tmp_path / "other.toml")
    assert code == 2 and "no reference vx, vy" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "other.toml").exists()
    code, out, err = run_cli(capsys, "estimate", bare, "--vehicle", vehicle, "--max-beta-std", "0", "--out", tmp_path / "e.csv")
    assert code == 2 and "max_beta_std" in err and not (tmp_path / "e.csv").exists()
    code, out, err = run_cli(capsys, "estimate", bare, "--vehicle", vehicle, "--max-beta-std", "0.002", "--out", tmp_path / "e.csv")
    assert code == 0, err
    written = pd.read_csv(tmp_path / "e.csv")
    low = written["status"].str.contains(LOW_CONFIDENCE)
    assert low.any() and (written.loc[low, "beta_std"] > 0.002).all() and (written.loc[~low, "beta_std"] <= 0.002).all()
