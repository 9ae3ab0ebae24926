"""A fleet of 200 logs of 60 s at 100 Hz through `vestim estimate FOLDER`: wall time on 1 and 2 workers and on a separate scheduler.

The logs come from the paper scenarios (paper, paper-params, paper-mu) simulated once
each at 0.1 ms, their 1 kHz sensors passed through the ESP sensor model with a seed per log,
repeated to 60 s on one time axis and kept at every 10th sample (100 Hz), in four
subfolders.  Run:

    python benchmarks/fleet_bench.py [--logs 200] [--observer smo] [--keep DIR] [--no-scheduler]

It prints the wall time of each `vestim estimate` run and checks that every run gives the
same fleet.parquet and the same estimate files.
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
from vestim.physics.params import default_vehicle_text
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.sensors import esp

SCENARIO_NAMES = ("paper", "paper-params", "paper-mu")
REPEATS, KEEP_EVERY = 4, 10  # 4 x 15 s = 60 s; 1 kHz -> 100 Hz


def build(folder: Path, count: int) -> None:
    names = SCENARIO_NAMES
    recorded = {name: run_scenario(SCENARIOS[name], dt=1e-4).columns for name in names}
    for index in range(count):
        name = names[index % len(names)]
        noisy = esp(seed=index).apply(recorded[name])
        rows = noisy["t"].size - 1
        frame = pd.DataFrame({column: np.tile(np.asarray(noisy[column])[:rows], REPEATS) for column in LOG_REQUIRED + LOG_OPTIONAL})
        frame["t"] = np.arange(len(frame)) * 1e-3
        path = folder / f"group{index % 4}" / f"{name}-{index:04d}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        frame.iloc[::KEEP_EVERY].to_csv(path, index=False)


def timed(command: list[str]) -> float:
    started = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(result.stderr or result.stdout)
    return time.perf_counter() - started


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def same_results(first: Path, second: Path) -> bool:
    a, b = pd.read_parquet(first / "fleet.parquet"), pd.read_parquet(second / "fleet.parquet")
    if not a.equals(b):
        return False
    return all(pd.read_parquet(path).equals(pd.read_parquet(second / path.relative_to(first))) for path in first.rglob("*_estimate.parquet"))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", type=int, default=200)
    parser.add_argument("--observer", default="smo")
    parser.add_argument("--keep", type=Path, default=None, help="folder for the files (default: a temporary one)")
    parser.add_argument("--no-scheduler", action="store_true", help="skip the run on a separate scheduler")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        logs = folder / "logs"
        shutil.rmtree(logs, ignore_errors=True)
        logs.mkdir(parents=True)
        build(logs, args.logs)
        vehicle = folder / "car.toml"
        vehicle.write_text(default_vehicle_text())
        base = [sys.executable, "-m", "vestim", "estimate", str(logs), "--vehicle", str(vehicle), "--observer", args.observer]
        runs = {}
        for workers in (2, 1):
            out = folder / f"out-{workers}"
            shutil.rmtree(out, ignore_errors=True)
            runs[f"{workers} worker(s)"] = (timed([*base, "--out", str(out), "--workers", str(workers)]), out)
        if not args.no_scheduler:
            port = free_port()
            scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--port", str(port), "--no-dashboard"],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
            worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
            try:
                time.sleep(3.0)
                out = folder / "out-scheduler"
                shutil.rmtree(out, ignore_errors=True)
                runs["separate scheduler, 2 workers"] = (timed([*base, "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"]), out)
            finally:
                worker.terminate()
                scheduler.terminate()
                worker.wait()
                scheduler.wait()
        table = pd.read_parquet(runs["2 worker(s)"][1] / "fleet.parquet")
        print(f"{len(table)} logs of {table['duration_s'].median():.0f} s at 100 Hz ({int(table['samples'].sum())} samples), {args.observer}:")
        reference = runs["2 worker(s)"][1]
        for label, (seconds, out) in runs.items():
            print(f"  {label}: {seconds:.1f} s wall; results {'identical' if same_results(reference, out) else 'DIFFERENT'} to 2 workers'")


if __name__ == "__main__":
    main()
