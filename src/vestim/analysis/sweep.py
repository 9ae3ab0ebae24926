"""Monte Carlo robustness sweeps: `vestim sweep`, on dask.distributed.

Each run draws the uncertain quantities of a :class:`Spread` from its own seed, records the
sensors of the scenario's truth at 1 kHz with ESP-level noise (seeded from the same run seed),
runs the observer on them with its perturbed vehicle, friction and initial state, and scores
it.  Every draw acts on the observer, never on the truth, so the truth is the same in every
run: a sweep simulates it once (:func:`sweep_truth`) and sends it to each worker once.  A run
depends on nothing but ``(scenario, spread, run seed, dt, observer)``, so its numbers do not
depend on how runs are scheduled: 1 worker, 2 workers or a cluster.

Runs are computed by a ``dask.distributed`` client: a ``LocalCluster`` with ``workers``
processes by default, or an existing scheduler (``tcp://host:8786``).  Finished runs are
written as they come, in small Parquet part files (each written atomically, named by the
smallest run index it holds) under ``OUT/parts/``; ``resume`` skips the runs found there
(a damaged part is removed and its runs computed again) and refuses other settings than
the recorded ones (``OUT/resume.json``).  A run that raises is recorded with its error
(``status``), never dropped; a worker that dies has its runs retried elsewhere.  The number
of runs, the plant step and the workers are bounded up front.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vestim.analysis.cluster import check_resume_settings, check_workers, dask_client, record_resume_settings
from vestim.analysis.spread import RunSetup, Spread, default_spread, run_seed, setup_run
from vestim.analysis.sweep_folder import read_parts, resume_settings, write_part
from vestim.constants import COARSE_STEP
from vestim.errors import InputError, shown
from vestim.estimators import get
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.io.files import write_json, write_table
from vestim.layout import ESTIMATE_FIELDS
from vestim.metrics import estimation_metrics
from vestim.physics.params import default_vehicle
from vestim.pipeline.steps import estimate_scenario, simulate, with_estimates
from vestim.plots import pyplot, save_figure
from vestim.simulation.scenario_files import get_scenario

#: Default plant step of a sweep run [s] (RK4; the observer runs on the 1 kHz sensor rows).
SWEEP_STEP = COARSE_STEP
#: Where a sweep's replay command takes the seed of the run it replays (its last word).
REPLAY_SEED = "{seed}"


def replay_with_seed(replay: str, seed) -> str:
    """A sweep's replay command for the run of ``seed``: its final :data:`REPLAY_SEED` replaced by ``seed`` as text.

    Nothing else in the command is a template (it is never a format string: a path or a
    damaged manifest may hold braces); a command without the placeholder is returned as it is.
    """
    return replay.removesuffix(REPLAY_SEED) + str(seed) if replay.endswith(REPLAY_SEED) else replay


#: Finished runs are written in part files of at most this many rows, at least this often [s].
PART_ROWS = 25
PART_SECONDS = 5.0
#: A run's worker may die this many times before the run is given up.
RETRIES = 3
#: States scored, and the metrics of each.
STATES = ESTIMATE_FIELDS


def sweep_truth(scenario, vehicle, gains, dt: float = SWEEP_STEP) -> dict:
    """The truth every run of a sweep of ``scenario`` shares: the plant's recorded columns, read-only.

    The plant alone (``observer=False``): each run makes its estimate on its own noisy sensors.
    The arrays are read-only, so no run can change what the next one reads.
    """
    return _read_only(simulate(scenario, vehicle, gains, dt=dt, observer=False))


def _read_only(columns: dict) -> dict:
    """``columns`` with every array made read-only (in place; also after they cross to a worker)."""
    for values in columns.values():
        np.asarray(values).setflags(write=False)
    return columns


def simulate_run(scenario, vehicle, gains, setup: RunSetup, dt: float = SWEEP_STEP, observer: str = SMO_NAME, friction=None, tuning=None,
                 truth: dict | None = None):  # fmt: skip
    """Truth, noisy 1 kHz sensors and the estimate of one run by the estimator ``observer``: the recorded columns.

    ``friction`` (a FrictionAdaptation): the estimator estimates the friction, from the one the run's draw tells it;
    ``tuning`` (a KalmanTuning, the vehicle file's): the Kalman filters' settings;
    ``truth``: the sweep's :func:`sweep_truth` (simulated here when not given).
    """
    estimator = get(observer, "estimator")
    columns = sweep_truth(scenario, vehicle, gains, dt) if truth is None else truth  # the estimate is made below, on the sensors
    result, sensed = estimate_scenario(
        estimator, scenario, vehicle, columns, setup.sensors, estimator.pick_options(gains, tuning),
        friction_scale=setup.friction, observer_vehicle=setup.vehicle, initial=setup.initial, friction=friction,
    )  # fmt: skip
    return with_estimates(columns, result, sensed)


def sweep_run(scenario_name: str, vehicle, gains, spread: Spread, run_index: int, run_seed: int, dt: float, observer: str, friction=None, tuning=None,
              truth: dict | None = None) -> dict:  # fmt: skip
    """One run of a sweep, as a flat row: index, seed, draws, errors, status.  Never raises.

    ``truth``: the sweep's :func:`sweep_truth`, shared by its runs (simulated by the run when not given).
    """
    row = {"run": run_index, "seed": run_seed, "status": "ok", "friction": "known" if friction is None else "estimate"}
    for name in spread.quantities:
        row[f"draw_{name}"] = float("nan")
    for state in STATES:
        row[f"rmse_{state}"] = row[f"max_abs_{state}"] = float("nan")
    row["convergence_time_vx"] = row["rmse_mu"] = float("nan")
    started = time.perf_counter()
    try:
        scenario = get_scenario(scenario_name)
        for name, value in spread.sample(run_seed).items():  # recorded first: a failing run keeps its draws
            row[f"draw_{name}"] = value
        setup = setup_run(scenario, vehicle, spread, run_seed)
        metrics = estimation_metrics(simulate_run(scenario, vehicle, gains, setup, dt, observer, friction, tuning, truth))
        for state in STATES:
            row[f"rmse_{state}"] = metrics["rmse"][state]
            row[f"max_abs_{state}"] = metrics["max_abs_error"][state]
        settled = metrics["convergence_time"]["vx"]
        row["convergence_time_vx"] = float("nan") if settled is None else settled
        row["rmse_mu"] = metrics.get("friction", {}).get("rmse", float("nan"))
        if not all(math.isfinite(row[f"rmse_{state}"]) for state in STATES):
            row["status"] = "failed: non-finite estimate"
    except Exception as error:  # a failing run is recorded, not dropped
        row["status"] = f"failed: {type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"[:300]
    row["seconds"] = time.perf_counter() - started
    return row


#: Most runs one dask task computes (a task's own cost, and the vehicle and spread sent with it, are paid once per batch).
RUNS_PER_TASK = 10
#: Fewest tasks per worker when there are enough runs: the last tasks of a sweep still spread over every worker.
TASKS_PER_WORKER = 8


#: Most runs of one sweep: a bound known up front (each run is a task's share, a row, a seed), not a memory error later.
MAX_RUNS = 10**6

def check_runs(runs) -> int:
    """``runs`` if it is a whole number from 1 to :data:`MAX_RUNS`; an :class:`~vestim.errors.InputError` (one line) otherwise."""
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= MAX_RUNS:
        raise InputError(f"the number of runs must be a whole number from 1 to {MAX_RUNS:.0e}, got {runs!r}")
    return runs


@dataclass(frozen=True)
class SweepResult:
    """The finished sweep: all runs and the summary."""

    runs: object  # DataFrame, one row per run, sorted by run index
    summary: dict
    computed: int  # runs computed in this call (the rest came from a resumed sweep)
    wall_time: float  # s


def run_sweep(
    scenario_name: str,
    runs: int,
    out_dir: Path,
    vehicle=None,
    gains=None,
    spread: Spread | None = None,
    seed: int = 0,
    workers: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    dt: float = SWEEP_STEP,
    observer: str = SMO_NAME,
    progress=None,
    friction=None,
    tuning=None,
) -> SweepResult:
    """Run (or finish) a sweep and write ``runs.parquet``, ``summary.json`` and figures into ``out_dir``.

    ``observer`` is a registered estimator's name; ``scheduler`` an existing dask scheduler's
    address (else a local cluster of ``workers`` processes); ``resume`` finishes the sweep
    whose runs are in ``out_dir`` without computing them again; ``friction`` (a
    FrictionAdaptation) makes the estimator estimate the friction; ``tuning`` (a KalmanTuning) sets the Kalman filters.
    """
    scenario = get_scenario(scenario_name)
    estimator = get(observer, "estimator")  # an unknown name fails here, not in every run
    if friction is not None:
        estimator.check_adapts()
    vehicle = default_vehicle() if vehicle is None else vehicle
    gains = scenario.gains if gains is None else gains
    spread = default_spread() if spread is None else spread
    check_runs(runs)
    scenario.check_plant_step(dt)  # each run's: before any run fails with it
    check_workers(workers, scheduler)
    out_dir = Path(out_dir)
    parts = out_dir / "parts"
    if parts.exists() and any(parts.iterdir()) and not resume:
        raise InputError(f"{shown(out_dir)}: holds runs of an earlier sweep; resume it or choose another output folder")
    parts.mkdir(parents=True, exist_ok=True)
    done = read_parts(parts)
    done_runs = set() if done.empty else set(int(r) for r in done["run"])
    if not done.empty:
        mismatched = [int(r) for r, s in zip(done["run"], done["seed"]) if r < runs and run_seed(seed, int(r)) != int(s)]
        if mismatched:
            raise InputError(f"{shown(out_dir)}: run {mismatched[0]} was made with another root seed; resume with the same seed")
        mode = "known" if friction is None else "estimate"
        if "friction" in done and (done["friction"] != mode).any():
            raise InputError(f"{shown(out_dir)}: its runs were made with another --friction than '{mode}'; resume with the same")
    recorded = resume_settings(scenario, seed, dt, observer, dict(vehicle=vehicle, gains=gains, spread=spread.quantities, friction=friction, tuning=tuning))
    check_resume_settings(out_dir, recorded, resume)
    record_resume_settings(out_dir, recorded)
    todo = [index for index in range(runs) if index not in done_runs]
    started = time.perf_counter()
    if todo:
        truth = _shared_truth(scenario, vehicle, gains, dt)

        def submit(client, batch, shared):
            return client.submit(
                sweep_runs, scenario.name, vehicle, gains, spread, batch, [run_seed(seed, index) for index in batch], dt, observer, friction, tuning, shared,
                key=f"vestim-runs-{seed}-{batch[0]}-{batch[-1]}", retries=RETRIES, pure=False,
            )  # fmt: skip

        def report(finished):
            if progress is not None:
                progress(len(done_runs) + finished, runs)

        _compute(todo, submit, parts, workers, scheduler, report, truth)
    table = read_parts(parts)
    table = table[table["run"] < runs].sort_values("run").drop_duplicates("run").reset_index(drop=True)
    summary = summarize(table, scenario_name, spread, seed, dt, observer)
    summary["friction"] = "known" if friction is None else "estimate"
    summary["wall_time_s"] = time.perf_counter() - started
    summary["runs_computed"] = len(todo)
    write_table(out_dir / "runs.parquet", table)
    write_json(out_dir / "summary.json", summary)
    plot_sweep(table, summary, out_dir)
    return SweepResult(runs=table, summary=summary, computed=len(todo), wall_time=summary["wall_time_s"])


def batches(todo: list, workers: int) -> list[list]:
    """``todo`` in consecutive batches, one dask task each: at most RUNS_PER_TASK runs, and at least TASKS_PER_WORKER tasks per worker where there are enough runs."""
    size = max(1, min(RUNS_PER_TASK, len(todo) // (TASKS_PER_WORKER * max(1, workers))))
    return [todo[start : start + size] for start in range(0, len(todo), size)]


def sweep_runs(scenario_name: str, vehicle, gains, spread: Spread, run_indices: list, run_seeds_: list, dt: float, observer: str, friction=None,
               tuning=None, truth: dict | None = None) -> list[dict]:  # fmt: skip
    """Several runs in one task (:func:`sweep_run` each): the vehicle, gains and spread cross to the worker once for all of them.

    ``truth``: the sweep's :func:`sweep_truth`; without it, the task simulates it once for its runs.
    """
    truth = _shared_truth(get_scenario(scenario_name), vehicle, gains, dt) if truth is None else _read_only(truth)
    return [sweep_run(scenario_name, vehicle, gains, spread, index, seed_of_run, dt, observer, friction, tuning, truth)
            for index, seed_of_run in zip(run_indices, run_seeds_)]  # fmt: skip


def _shared_truth(scenario, vehicle, gains, dt: float) -> dict | None:
    """:func:`sweep_truth`, or None when the plant fails: then each run simulates it again and records the failure as its status."""
    try:
        return sweep_truth(scenario, vehicle, gains, dt)
    except Exception:  # noqa: BLE001 - recorded per run by sweep_run
        return None


def _compute(todo: list, submit, parts: Path, workers: int, scheduler: str | None, progress, truth: dict | None) -> None:
    """Compute the runs ``todo`` on dask in batches (``submit(client, batch, shared)`` -> rows), writing part files as they finish.

    ``truth`` is sent to every worker once (``shared``, a dask future), not with every task.
    """
    from dask.distributed import as_completed

    client, cluster = dask_client(workers, scheduler)
    try:
        shared = None if truth is None else client.scatter([truth], broadcast=True, hash=False)[0]  # a list: one future for the whole dict
        futures = [submit(client, batch, shared) for batch in batches(todo, workers)]
        pending, last_write, finished = [], time.perf_counter(), 0
        for future in as_completed(futures):
            rows = future.result()
            pending.extend(rows)
            finished += len(rows)
            progress(finished)
            if len(pending) >= PART_ROWS or time.perf_counter() - last_write > PART_SECONDS:
                write_part(parts, pending)
                pending, last_write = [], time.perf_counter()
        if pending:
            write_part(parts, pending)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def summarize(table, scenario_name, spread: Spread, seed: int, dt: float, observer: str) -> dict:
    """Percentiles 50/90/99 of each error, failures, the most influential quantities, the 5 worst runs."""
    ok = table[table["status"] == "ok"]
    summary = {
        "scenario": scenario_name,
        "observer": observer,
        "spread": spread.source,
        "seed": seed,
        "dt": dt,
        "runs": int(len(table)),
        "failed": int((table["status"] != "ok").sum()),
        "percentiles": {},
        "influence_on_rmse_vy": {},
        "worst_runs": [],
    }
    for column in [f"rmse_{s}" for s in STATES] + [f"max_abs_{s}" for s in STATES] + ["convergence_time_vx", "rmse_mu"]:
        if column not in ok:  # runs of a sweep made before the column existed
            continue
        values = ok[column].to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        summary["percentiles"][column] = {p: (float(np.percentile(values, int(p[1:]))) if values.size else None) for p in ("p50", "p90", "p99")}
    for name in spread.quantities:
        draws = ok[f"draw_{name}"].to_numpy(dtype=float)
        if ok.shape[0] > 2 and np.std(draws) > 0:
            summary["influence_on_rmse_vy"][name] = float(_rank_correlation(draws, ok["rmse_vy"].to_numpy(dtype=float)))
    worst = ok.sort_values("rmse_vy", ascending=False).head(5)
    summary["worst_runs"] = [{"run": int(r.run), "seed": int(r.seed), "rmse_vy": float(r.rmse_vy), "rmse_vx": float(r.rmse_vx)} for r in worst.itertuples()]
    return summary


def _rank_correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation."""
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def plot_sweep(table, summary: dict, directory: Path) -> list:
    """``histograms.png`` of the errors and ``influence.png`` (vy RMSE against the most influential draws)."""
    plt = pyplot()
    ok = table[table["status"] == "ok"]
    paths = []
    figure, axes = plt.subplots(1, 3, figsize=(12.0, 3.8))
    for axis, state, unit in zip(axes, STATES, ("m/s", "m/s", "rad/s")):
        axis.hist(ok[f"rmse_{state}"], bins=30, color="tab:blue", alpha=0.8)
        axis.set_xlabel(f"RMSE {state} [{unit}]")
        axis.grid(True, alpha=0.3)
    axes[0].set_ylabel("runs")
    figure.suptitle(f"{summary['scenario']}: {len(ok)} runs ({summary['failed']} failed)")
    figure.tight_layout()
    paths.append(save_figure(figure, Path(directory) / "histograms.png"))
    influence = sorted(summary["influence_on_rmse_vy"].items(), key=lambda item: -abs(item[1]))[:3]
    if influence:
        figure, axes = plt.subplots(1, len(influence), figsize=(4.0 * len(influence), 3.8), squeeze=False)
        for axis, (name, rho) in zip(axes[0], influence):
            axis.scatter(ok[f"draw_{name}"], ok["rmse_vy"], s=8)
            axis.set_xlabel(f"{name} draw")
            axis.set_title(f"rank correlation {rho:+.2f}", fontsize=9)
            axis.grid(True, alpha=0.3)
        axes[0][0].set_ylabel("RMSE vy [m/s]")
        figure.tight_layout()
        paths.append(save_figure(figure, Path(directory) / "influence.png"))
    return paths
