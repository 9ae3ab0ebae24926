"""The estimator registry: a toy estimator registered here, in the test only, appears in every study.

The toy is a constant-velocity estimator (vx from the wheel speeds, vy = 0, the measured yaw
rate): registering it is the whole change, and compare, sweep, reliability and validate
run it because they iterate the registry.
"""

import dataclasses

import numpy as np
import pytest

from vestim.errors import InputError
from vestim.estimators import EstimateResult, Estimator, estimators, get, names, registered
from vestim.layout import M_OMEGA, M_YAW_RATE

TOY = "toy_constant_velocity"


@dataclasses.dataclass(frozen=True)
class ToyOptions:
    speed_factor: float = 1.0  # the estimated vx over the wheel-speed vx


def _toy_batch(vehicle, times, measurements, options, initial):
    vx = options.speed_factor * vehicle.wheel_radius * np.mean(measurements[:, M_OMEGA : M_OMEGA + 4], axis=1)
    return EstimateResult(estimator=TOY, t=np.asarray(times), vx=vx, vy=np.zeros_like(vx), yaw_rate=measurements[:, M_YAW_RATE].copy())


def toy():
    return Estimator(name=TOY, summary="constant velocity (a test's toy)", role="estimator", batch=_toy_batch, defaults=ToyOptions())


def test_the_registry_lists_the_shipped_estimators_in_order():
    assert names("estimator")[:3] == ("smo", "ekf", "ukf")
    assert set(names("reference")) >= {"wheel_speed_vx", "zero_vy", "open_loop"}
    assert all(estimator.role == "estimator" for estimator in estimators("estimator"))


def test_registered_is_scoped_and_names_are_unique():
    with registered(toy()):
        assert TOY in names("estimator")
        with pytest.raises(ValueError, match="already registered"):
            from vestim.estimators import register

            register(toy())
    assert TOY not in names()
    with pytest.raises(InputError, match="unknown estimator"):
        get(TOY)


def test_options_are_picked_by_type_and_checked():
    estimator = toy()
    assert estimator.pick_options(None, 3.0, ToyOptions(2.0)) == ToyOptions(2.0)
    assert estimator.pick_options(None) is None
    with pytest.raises(TypeError):
        estimator.run(None, np.zeros(1), np.zeros((1, 12)), options=object())


@pytest.fixture(scope="module")
def paper_log():
    """The paper scenario at 0.1 ms as a log with a reference (truth vx, vy)."""
    from vestim.io.logs import Log
    from vestim.layout import LOG_REQUIRED
    from vestim.pipeline.steps import simulate
    from vestim.simulation.scenarios import SCENARIOS

    columns = simulate(SCENARIOS["paper"], dt=1e-4)
    return Log(columns={name: columns[name] for name in LOG_REQUIRED + ("vx", "vy")}, source="paper")


def test_toy_appears_in_compare(paper_log):
    from vestim.analysis.compare import log_data, run_comparison
    from vestim.physics.params import default_vehicle

    with registered(toy()):
        comparison = run_comparison(log_data(paper_log, default_vehicle()))
    rows = {row["estimator"]: row for row in comparison.rows}
    assert TOY in rows and "smo" in rows
    assert rows[TOY]["rmse_vy"] == pytest.approx(rows["zero_vy"]["rmse_vy"])  # vy = 0, scored as an estimator


def test_toy_appears_in_reliability():
    from vestim.analysis.reliability import cases, run_case

    with registered(toy()):
        rows = run_case(cases(["bias-ay"])[0])
    assert [row["estimator"] for row in rows][-1] == TOY
    assert all(row["finite"] for row in rows)


def test_toy_appears_in_validate(paper_log):
    from vestim.analysis.validation import validate
    from vestim.physics.params import default_vehicle_file

    with registered(toy()):
        result = validate(paper_log, default_vehicle_file(), split=8.0, trials=3)
    names_scored = [row["estimator"] for row in result.rows]
    assert TOY in names_scored and "linear_kf" in names_scored
    tuned = [row["estimator"] for row in result.rows if row["settings"] == "tuned"]
    assert "smo" in tuned and TOY not in tuned  # the toy has no search space: scored with the file's settings only
    assert {"smo", "smo+tuned", TOY} <= set(result.estimates) and f"{TOY}+tuned" not in result.estimates


def test_toy_appears_in_sweep(tmp_path):
    from dask.distributed import LocalCluster

    from vestim.analysis.sweep import run_sweep

    with registered(toy()), LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        result = run_sweep("paper-mu", 2, tmp_path / "sweep", scheduler=cluster.scheduler_address, observer=TOY, dt=1e-4)
    assert result.summary["observer"] == TOY
    assert list(result.runs["status"]) == ["ok", "ok"]
