"""Monte Carlo robustness sweeps: `vestim sweep`, on dask.distributed.

Each run draws the uncertain quantities of a :class:`Spread` from its own seed, simulates the
scenario's truth, records the sensors at 1 kHz with ESP-level noise (seeded from the same run
seed), runs the observer on them with its perturbed vehicle, friction and initial state, and
scores it.  A run depends on nothing but ``(scenario, spread, run seed, dt, observer)``, so
its numbers do not depend on how runs are scheduled: 1 worker, 2 workers or a cluster.

Runs are computed by a ``dask.distributed`` client: a ``LocalCluster`` with ``workers``
processes by default, or an existing scheduler (``tcp://host:8786``).  Finished runs are
written as they come, in small Parquet part files (each written atomically) under
``OUT/parts/``; ``resume`` skips the runs found there.  A run that raises is recorded with its
error (``status``), never dropped; a worker that dies has its runs retried elsewhere.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vestim.errors import InputError
from vestim.checks import read_toml

#: Quantities a spread may set, and what they act on.
VEHICLE_QUANTITIES = ("mass", "yaw_inertia", "lf", "lr", "track_front", "track_rear", "cg_height", "wheel_radius")
OTHER_QUANTITIES = ("friction", "initial_vx", "initial_vy", "initial_yaw_rate", "noise")
QUANTITIES = VEHICLE_QUANTITIES + OTHER_QUANTITIES
#: Default plant step of a sweep run [s] (RK4; the observer runs on the 1 kHz sensor rows).
SWEEP_STEP = 1e-4
#: Finished runs are written in part files of at most this many rows, at least this often [s].
PART_ROWS = 25
PART_SECONDS = 5.0
#: A run's worker may die this many times before the run is given up.
RETRIES = 3
#: States scored, and the metrics of each.
STATES = ("vx", "vy", "yaw_rate")


@dataclass(frozen=True)
class Distribution:
    """How one uncertain quantity is drawn: uniform [low, high] or normal (mean, std).

    ``relative``: the draw ``x`` makes the value ``nominal * (1 + x)``; otherwise it is added
    (``nominal + x``; for the initial state, to the scenario's observer state).
    """

    kind: str  # "uniform" or "normal"
    relative: bool
    low: float = 0.0
    high: float = 0.0
    mean: float = 0.0
    std: float = 0.0

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(rng.normal(self.mean, self.std))


@dataclass(frozen=True)
class Spread:
    """The uncertain quantities of a sweep, drawn in the fixed order of :data:`QUANTITIES`."""

    quantities: dict = field(default_factory=dict)  # name -> Distribution
    source: str = "<default>"

    def sample(self, seed: int) -> dict:
        """The draws of one run: quantity -> the draw (a relative factor - 1 or an offset)."""
        # each quantity draws from its own stream (seed, quantity): adding a quantity to a
        # spread does not change the others' draws
        return {
            name: self.quantities[name].draw(np.random.default_rng([seed, QUANTITIES.index(name)]))
            for name in QUANTITIES
            if name in self.quantities
        }


def default_spread() -> Spread:
    """The paper's +-15% vehicle parameters (not the wheel radius), friction -20..+10%, ESP noise as is.

    The initial error is the scenario's (the paper's); the noise factor is 0 (exactly the ESP levels).
    """
    uniform = lambda low, high: Distribution(kind="uniform", relative=True, low=low, high=high)  # noqa: E731
    quantities = {name: uniform(-0.15, 0.15) for name in VEHICLE_QUANTITIES if name != "wheel_radius"}
    quantities["friction"] = uniform(-0.2, 0.1)
    return Spread(quantities=quantities, source="<default spread>")


def load_spread(path: str | Path) -> Spread:
    """Read a spread file: one ``[spread.<quantity>]`` table each (see docs/sweep.md)."""
    path = Path(path)
    data = read_toml(path, "spread file")
    unknown = sorted(set(data) - {"spread"})
    if unknown:
        raise InputError(f"{path}: unknown table or key '{unknown[0]}' (expected [spread.<quantity>] tables)")
    tables = data.get("spread", {})
    if not isinstance(tables, dict):
        raise InputError(f"{path}: 'spread' must be a table")
    quantities = {}
    for name, table in tables.items():
        where = f"{path}: spread.{name}"
        if name not in QUANTITIES:
            raise InputError(f"{where}: unknown quantity (known: {', '.join(QUANTITIES)})")
        if not isinstance(table, dict):
            raise InputError(f"{where} must be a table")
        kind = table.get("distribution")
        allowed = {"distribution", "relative", "low", "high"} if kind == "uniform" else {"distribution", "relative", "mean", "std"}
        if kind not in ("uniform", "normal"):
            raise InputError(f"{where}: distribution must be \"uniform\" or \"normal\", got {kind!r}")
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise InputError(f"{where}: unknown key '{unknown[0]}' for a {kind} distribution")
        relative = table.get("relative", name in VEHICLE_QUANTITIES + ("friction", "noise"))
        if not isinstance(relative, bool):
            raise InputError(f"{where}: relative must be true or false")
        numbers = {}
        for key in allowed - {"distribution", "relative"}:
            if key not in table:
                raise InputError(f"{where}: missing key '{key}'")
            value = table[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{where}: {key} must be a number, got {value!r}")
            numbers[key] = float(value)
        if kind == "uniform" and not numbers["low"] <= numbers["high"]:
            raise InputError(f"{where}: low must not exceed high")
        if kind == "normal" and numbers["std"] < 0:
            raise InputError(f"{where}: std must be >= 0")
        if relative and min(numbers.get("low", numbers.get("mean", 0) - 4 * numbers.get("std", 0)), 0) <= -1.0:
            raise InputError(f"{where}: a relative draw must stay above -1 (the value would change sign)")
        quantities[name] = Distribution(kind=kind, relative=relative, **numbers)
    return Spread(quantities=quantities, source=str(path))


def run_seeds(seed: int, runs: int) -> list[int]:
    """The seed of each run of a sweep: independent streams of one root seed (numpy SeedSequence)."""
    children = np.random.SeedSequence(seed).spawn(runs)
    return [int(child.generate_state(1, dtype=np.uint32)[0]) for child in children]


@dataclass(frozen=True)
class RunSetup:
    """What one run's observer knows: its vehicle, friction factor, initial state; and the sensor model."""

    vehicle: object  # the observer's Vehicle
    friction: float  # factor on the true friction
    initial: tuple  # (vx, vy, r)
    sensors: object  # SensorModel
    draws: dict  # the sampled values


def setup_run(scenario, vehicle, spread: Spread, run_seed: int) -> RunSetup:
    """Apply one run's draws to the scenario's observer."""
    from vestim.simulation.sensors import esp

    draws = spread.sample(run_seed)
    base = scenario.observer_vehicle(vehicle)
    changes = {}
    for name in VEHICLE_QUANTITIES:
        if name in draws:
            nominal = getattr(base, name)
            changes[name] = nominal * (1.0 + draws[name]) if spread.quantities[name].relative else nominal + draws[name]
    observer_vehicle = base.replace(**changes) if changes else base
    friction = scenario.observer_friction
    if "friction" in draws:
        friction = friction * (1.0 + draws["friction"]) if spread.quantities["friction"].relative else friction + draws["friction"]
    initial = list(scenario.observer_initial)
    for index, name in enumerate(("initial_vx", "initial_vy", "initial_yaw_rate")):
        if name in draws:
            initial[index] = initial[index] * (1.0 + draws[name]) if spread.quantities[name].relative else initial[index] + draws[name]
    noise = esp(seed=run_seed)
    if "noise" in draws:
        factor = 1.0 + draws["noise"] if spread.quantities["noise"].relative else draws["noise"]
        noise = type(noise)(noise={k: max(v * factor, 0.0) for k, v in noise.noise.items()}, seed=run_seed, name="esp-scaled")
    if friction <= 0:
        raise InputError(f"run seed {run_seed}: the sampled friction factor {friction:.3g} is not positive")
    return RunSetup(vehicle=observer_vehicle, friction=friction, initial=tuple(initial), sensors=noise, draws=draws)


def simulate_run(scenario, vehicle, gains, setup: RunSetup, dt: float = SWEEP_STEP, observer: str = "smo"):
    """Truth, noisy 1 kHz sensors and the observer's estimate of one run: the recorded columns."""
    from vestim.analysis.compare import measurement_rows_from_columns
    from vestim.estimators import ESTIMATORS
    from vestim.simulation.loop import run_scenario

    result = run_scenario(scenario, vehicle, gains, dt=dt)
    columns = dict(result.columns)
    sensed = setup.sensors.apply(columns)
    rows = measurement_rows_from_columns(sensed, setup.friction)
    extra = {"gains": gains} if observer == "smo" else {}
    estimate = ESTIMATORS[observer](setup.vehicle, columns["t"], rows, initial=setup.initial, **extra)
    for name in ("ax", "ay", "yaw_rate", "steer") + tuple(f"omega_{w}" for w in ("fl", "fr", "rl", "rr")):
        columns[f"{name}_measured"] = sensed[name]
    columns.update(vx_hat=estimate.vx, vy_hat=estimate.vy, yaw_rate_hat=estimate.yaw_rate)
    return columns


def sweep_run(scenario_name: str, vehicle, gains, spread: Spread, run_index: int, run_seed: int, dt: float, observer: str) -> dict:
    """One run of a sweep, as a flat row: index, seed, draws, errors, status.  Never raises."""
    from vestim.pipeline.metrics import estimation_metrics
    from vestim.simulation.scenarios import get_scenario

    row = {"run": run_index, "seed": run_seed, "status": "ok"}
    for name in spread.quantities:
        row[f"draw_{name}"] = float("nan")
    for state in STATES:
        row[f"rmse_{state}"] = row[f"max_abs_{state}"] = float("nan")
    row["convergence_time_vx"] = float("nan")
    started = time.perf_counter()
    try:
        scenario = get_scenario(scenario_name)
        for name, value in spread.sample(run_seed).items():  # recorded first: a failing run keeps its draws
            row[f"draw_{name}"] = value
        setup = setup_run(scenario, vehicle, spread, run_seed)
        metrics = estimation_metrics(simulate_run(scenario, vehicle, gains, setup, dt, observer))
        for state in STATES:
            row[f"rmse_{state}"] = metrics["rmse"][state]
            row[f"max_abs_{state}"] = metrics["max_abs_error"][state]
        settled = metrics["convergence_time"]["vx"]
        row["convergence_time_vx"] = float("nan") if settled is None else settled
        if not all(math.isfinite(row[f"rmse_{state}"]) for state in STATES):
            row["status"] = "failed: non-finite estimate"
    except Exception as error:  # a failing run is recorded, not dropped
        row["status"] = f"failed: {type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"[:300]
    row["seconds"] = time.perf_counter() - started
    return row


def _read_parts(parts: Path):
    import pandas as pd

    files = sorted(parts.glob("part-*.parquet"))
    if not files:
        return pd.DataFrame()
    return pd.concat([pd.read_parquet(path) for path in files], ignore_index=True)


def _write_part(parts: Path, rows: list) -> None:
    import pandas as pd

    from vestim.io.files import write_table

    existing = len(list(parts.glob("part-*.parquet")))
    write_table(parts / f"part-{existing:06d}.parquet", pd.DataFrame(rows))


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
    observer: str = "smo",
    progress=None,
) -> SweepResult:
    """Run (or finish) a sweep and write ``runs.parquet``, ``summary.json`` and figures into ``out_dir``."""
    from dask.distributed import Client, LocalCluster, as_completed

    from vestim.physics.params import default_vehicle
    from vestim.simulation.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    vehicle = default_vehicle() if vehicle is None else vehicle
    gains = scenario.gains if gains is None else gains
    spread = default_spread() if spread is None else spread
    if not (isinstance(runs, int) and runs >= 1):
        raise InputError(f"--runs must be a positive integer, got {runs!r}")
    out_dir = Path(out_dir)
    parts = out_dir / "parts"
    if parts.exists() and any(parts.iterdir()) and not resume:
        raise InputError(f"{out_dir}: holds runs of an earlier sweep; pass --resume to finish it or choose another --out")
    parts.mkdir(parents=True, exist_ok=True)
    seeds = run_seeds(seed, runs)
    done = _read_parts(parts)
    done_runs = set() if done.empty else set(int(r) for r in done["run"])
    if not done.empty:
        mismatched = [int(r) for r, s in zip(done["run"], done["seed"]) if r < runs and seeds[int(r)] != int(s)]
        if mismatched:
            raise InputError(f"{out_dir}: run {mismatched[0]} was made with another --seed; resume with the same seed")
    todo = [index for index in range(runs) if index not in done_runs]
    started = time.perf_counter()
    if todo:
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            cluster = None
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as error:
                raise InputError(f"cannot reach the dask scheduler at {scheduler} ({error})") from None
        try:
            futures = [
                client.submit(sweep_run, scenario.name, vehicle, gains, spread, index, seeds[index], dt, observer, key=f"vestim-run-{seed}-{index}", retries=RETRIES, pure=False)
                for index in todo
            ]
            pending, last_write, finished = [], time.perf_counter(), 0
            for future in as_completed(futures):
                pending.append(future.result())
                finished += 1
                if progress is not None:
                    progress(len(done_runs) + finished, runs)
                if len(pending) >= PART_ROWS or time.perf_counter() - last_write > PART_SECONDS:
                    _write_part(parts, pending)
                    pending, last_write = [], time.perf_counter()
            if pending:
                _write_part(parts, pending)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    table = _read_parts(parts)
    table = table[table["run"] < runs].sort_values("run").drop_duplicates("run").reset_index(drop=True)
    summary = summarize(table, scenario_name, spread, seed, dt, observer)
    summary["wall_time_s"] = time.perf_counter() - started
    summary["runs_computed"] = len(todo)
    from vestim.io.files import write_json, write_table

    write_table(out_dir / "runs.parquet", table)
    write_json(out_dir / "summary.json", summary)
    plot_sweep(table, summary, out_dir)
    return SweepResult(runs=table, summary=summary, computed=len(todo), wall_time=summary["wall_time_s"])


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
    for column in [f"rmse_{s}" for s in STATES] + [f"max_abs_{s}" for s in STATES] + ["convergence_time_vx"]:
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
    from vestim.plots import _pyplot, _save

    plt = _pyplot()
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
    paths.append(_save(figure, Path(directory) / "histograms.png"))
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
        paths.append(_save(figure, Path(directory) / "influence.png"))
    return paths
