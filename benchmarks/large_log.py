"""A 1 h drive at 1 kHz (3.6 million rows) through `vestim estimate`: wall time and peak memory.

The log is the `paper` scenario's 15 s of sensor rows (1 kHz) repeated 240 times on one
continuous time axis (the speed jumps back at each repetition; the estimator copes); ``--hours``
makes it longer or shorter, to show that the peak memory does not grow with the length.  Run:

    python benchmarks/large_log.py [--format csv|parquet|both] [--observer NAME ...] [--hours H] [--keep DIR]

It prints one line per format: rows, file size, wall time and peak resident memory of the
`vestim estimate` process (from /usr/bin/time when present, else from the resource module).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from vestim.estimators import names
from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
from vestim.physics.params import default_vehicle_text
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

REPEATS = 240  # 240 x 15 s = 1 h


def build(folder: Path, formats, repeats: int = REPEATS) -> dict:
    columns = run_scenario(SCENARIOS["paper"], dt=1e-3).columns
    rows = columns["t"].size - 1  # drop the last row: the next repetition starts there
    frame = pd.DataFrame({name: np.tile(columns[name][:rows], repeats) for name in LOG_REQUIRED + LOG_OPTIONAL})
    frame["t"] = np.arange(len(frame)) * 1e-3
    paths = {}
    if "parquet" in formats:
        paths["parquet"] = folder / "hour.parquet"
        frame.to_parquet(paths["parquet"], index=False)
    if "csv" in formats:
        import pyarrow as pa
        import pyarrow.csv

        paths["csv"] = folder / "hour.csv"
        pyarrow.csv.write_csv(pa.Table.from_pandas(frame, preserve_index=False), paths["csv"])
    return paths


def measure(log: Path, vehicle: Path, observer: str) -> tuple[float, float]:
    return measured([sys.executable, "-m", "vestim", "estimate", str(log), "--vehicle", str(vehicle), "--observer", observer,
                     "--out", str(log.with_suffix(".est.parquet"))])  # fmt: skip


def measured(command: list) -> tuple[float, float]:
    """The wall time [s] and peak resident memory [MiB] of ``command`` (from /usr/bin/time when present, else the resource module's children's peak)."""
    time_tool = Path("/usr/bin/time")
    started = time.perf_counter()
    if time_tool.exists():
        result = subprocess.run([str(time_tool), "-f", "%M", *command], capture_output=True, text=True)
        wall = time.perf_counter() - started
        peak_kib = float(result.stderr.strip().splitlines()[-1]) if result.returncode == 0 else float("nan")
    else:
        result = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - started
        peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if result.returncode != 0:
        raise SystemExit(result.stderr)
    return wall, peak_kib / 1024.0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--format", choices=("csv", "parquet", "both"), default="both")
    parser.add_argument("--keep", type=Path, default=None, help="folder for the files (default: a temporary one)")
    parser.add_argument("--observer", action="append", default=None, help="estimator (repeatable; default: every model-based estimator)")
    parser.add_argument("--hours", type=float, default=1.0, help="length of the drive [h] (default 1)")
    args = parser.parse_args()
    repeats = max(1, round(args.hours * REPEATS))
    formats = ("csv", "parquet") if args.format == "both" else (args.format,)
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        vehicle = folder / "car.toml"
        vehicle.write_text(default_vehicle_text())
        observers = args.observer or list(names("estimator"))
        for name, path in build(folder, formats, repeats).items():
            for observer in observers:
                wall, peak = measure(path, vehicle, observer)
                rows = 15000 * repeats
                print(f"{name}, {observer}: {rows} rows, {path.stat().st_size / 1e6:.0f} MB, vestim estimate {wall:.1f} s wall, peak memory {peak:.0f} MiB",
                      flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
