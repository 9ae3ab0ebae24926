"""Monte Carlo sweeps: scheduling does not change the numbers, resume does not recompute, failures are kept."""

import json
import socket
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from vestim.analysis.spread import Distribution, Spread, default_spread, load_spread, run_seeds
from vestim.analysis.sweep import run_sweep, sweep_run, sweep_runs, sweep_truth
from vestim.errors import InputError

STEP = 1e-3  # coarse plant step: these tests are about the machinery, not the numbers


def _numbers(frame):
    return frame.drop(columns=["seconds"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory):
    return run_sweep("paper-mu", 4, tmp_path_factory.mktemp("two"), seed=11, workers=2, dt=STEP)


def test_same_numbers_on_one_and_two_workers(two_workers, tmp_path):
    one = run_sweep("paper-mu", 4, tmp_path / "one", seed=11, workers=1, dt=STEP)
    assert _numbers(one.runs).equals(_numbers(two_workers.runs))
    assert (one.runs["status"] == "ok").all()
    assert len(set(one.runs["seed"])) == 4


def test_outputs(two_workers):
    summary = two_workers.summary
    assert summary["runs"] == 4 and summary["failed"] == 0
    assert set(summary["percentiles"]["rmse_vy"]) == {"p50", "p90", "p99"}
    assert len(summary["worst_runs"]) == 4
    assert summary["worst_runs"][0]["rmse_vy"] == two_workers.runs["rmse_vy"].max()
    assert "friction" in summary["influence_on_rmse_vy"]


def test_resume_completes_without_recomputing(two_workers, tmp_path):
    out = tmp_path / "resumed"
    first = run_sweep("paper-mu", 2, out, seed=11, workers=1, dt=STEP)  # as if interrupted after 2 runs
    assert first.computed == 2
    with pytest.raises(InputError, match="earlier sweep; resume it"):
        run_sweep("paper-mu", 4, out, seed=11, workers=1, dt=STEP)
    with pytest.raises(InputError, match="another root seed"):
        run_sweep("paper-mu", 4, out, seed=12, workers=1, dt=STEP, resume=True)
    finished = run_sweep("paper-mu", 4, out, seed=11, workers=1, dt=STEP, resume=True)
    assert finished.computed == 2
    assert _numbers(finished.runs).equals(_numbers(two_workers.runs))
    again = run_sweep("paper-mu", 4, out, seed=11, workers=1, dt=STEP, resume=True)
    assert again.computed == 0


def test_failing_runs_are_recorded(tmp_path):
    hopeless = Spread(quantities={"friction": Distribution(kind="uniform", relative=True, low=-1.6, high=0.0)})
    result = run_sweep("paper", 6, tmp_path, spread=hopeless, seed=3, workers=1, dt=STEP)
    failed = result.runs[result.runs["status"] != "ok"]
    assert len(result.runs) == 6
    assert 0 < len(failed) < 6  # the draws below -1 make the friction negative
    assert all("friction" in status for status in failed["status"])
    assert (failed["draw_friction"] < -1).all() and np.isnan(failed["rmse_vy"]).all()
    assert result.summary["failed"] == len(failed)


def test_the_shared_truth_gives_each_run_the_numbers_it_gets_alone(two_workers):
    # the sweep simulates the truth once; a run that simulates its own (a replay) must get the same row
    from vestim.physics.params import default_vehicle
    from vestim.simulation.scenario_files import get_scenario

    scenario, vehicle, spread = get_scenario("paper-mu"), default_vehicle(), default_spread()
    seeds = [int(s) for s in two_workers.runs["seed"]]
    alone = [sweep_run("paper-mu", vehicle, scenario.gains, spread, index, seed, STEP, "smo") for index, seed in enumerate(seeds)]
    truth = sweep_truth(scenario, vehicle, scenario.gains, STEP)
    shared = sweep_runs("paper-mu", vehicle, scenario.gains, spread, list(range(4)), seeds, STEP, "smo", truth=truth)
    assert _numbers(pd.DataFrame(alone)).equals(_numbers(pd.DataFrame(shared)))
    assert _numbers(pd.DataFrame(shared)).equals(_numbers(two_workers.runs))
    with pytest.raises(ValueError, match="read-only"):
        truth["vx"][0] = 0.0  # no run can change what the next one reads


def test_run_seeds_are_stable_and_independent():
    assert run_seeds(5, 3) == run_seeds(5, 3)
    assert run_seeds(5, 4)[:3] == run_seeds(5, 3)
    assert len(set(run_seeds(5, 100))) == 100


def test_spread_files(tmp_path):
    good = tmp_path / "spread.toml"
    good.write_text('[spread.mass]\ndistribution = "normal"\nmean = 0.0\nstd = 0.05\n[spread.initial_vx]\ndistribution = "uniform"\nlow = -1.0\nhigh = 1.0\n')
    spread = load_spread(good)
    assert spread.quantities["mass"].relative and not spread.quantities["initial_vx"].relative
    draws = spread.sample(7)
    assert set(draws) == {"mass", "initial_vx"} and draws == spread.sample(7)
    for text, message in (
        ('[spread.colour]\ndistribution = "uniform"\nlow = 0\nhigh = 1\n', "unknown quantity"),
        ('[spread.mass]\ndistribution = "cauchy"\n', "uniform"),
        ('[spread.mass]\ndistribution = "uniform"\nlow = 0.2\nhigh = 0.1\n', "low must not exceed high"),
        ('[spread.mass]\ndistribution = "uniform"\nlow = -1.5\nhigh = 0.1\n', "above -1"),
        ('[spread.mass]\ndistribution = "normal"\nmean = 0\n', "missing key 'std'"),
        ('[spread.mass]\ndistribution = "uniform"\nlow = 0\nhigh = 1\nmean = 3\n', "unknown key 'mean'"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(InputError, match=message):
            load_spread(bad)
    assert "wheel_radius" not in default_spread().quantities


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_separate_scheduler_and_worker_give_the_same_numbers(two_workers, tmp_path):
    port = _free_port()
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    scheduler = subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        time.sleep(3.0)
        out = tmp_path / "cluster"
        result = subprocess.run(
            [sys.executable, "-m", "vestim", "sweep", "paper-mu", "--runs", "4", "--seed", "11", "--dt", str(STEP), "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(out)],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        assert _numbers(pd.read_parquet(out / "runs.parquet")).equals(_numbers(two_workers.runs))
        assert json.loads((out / "summary.json").read_text())["runs"] == 4
    finally:
        for process in (worker, scheduler):
            process.terminate()
            process.wait(timeout=30)


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "vestim", "sweep", "paper", "--runs", "2", "--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--out", str(tmp_path / "x")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "cannot reach the dask scheduler" in result.stderr and len(result.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("count, workers", [(1, 2), (7, 2), (400, 2), (10_000, 2), (35, 1)])
def test_batches_cover_every_run_once_in_order(count, workers):
    from vestim.analysis.sweep import RUNS_PER_TASK, TASKS_PER_WORKER, batches

    todo = list(range(3, 3 + count))
    made = batches(todo, workers)
    assert [index for batch in made for index in batch] == todo
    assert max(len(batch) for batch in made) <= RUNS_PER_TASK
    assert len(made) >= min(count, TASKS_PER_WORKER * workers)


def test_a_sweep_with_the_friction_estimated_is_its_own(tmp_path):
    from vestim.jobs.studies import sweep_and_write

    out = tmp_path / "mu"
    summary = sweep_and_write("paper-mu", 2, seed=3, workers=1, out_dir=out, dt=STEP, friction="estimate")
    runs = pd.read_parquet(out / "runs.parquet")
    assert set(runs["friction"]) == {"estimate"} and runs["rmse_mu"].notna().all()
    assert "--friction estimate --seed" in summary  # the replay command says so
    known = run_sweep("paper-mu", 2, tmp_path / "known", seed=3, workers=1, dt=STEP)
    assert set(known.runs["friction"]) == {"known"} and (known.runs["seed"] == runs["seed"]).all()  # the same draws
    assert not np.array_equal(known.runs["rmse_vy"], runs["rmse_vy"])
    with pytest.raises(InputError, match="another --friction"):
        run_sweep("paper-mu", 3, out, seed=3, workers=1, dt=STEP, resume=True)
