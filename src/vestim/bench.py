"""`vestim bench`: what the compiled kernels cost on this machine (medians of repetitions).

- plant + SMO per step on the `paper` scenario at the paper's 5 us step, compiled;
- the same steps run uncompiled (``NUMBA_DISABLE_JIT=1``: every kernel through its Python
  function), in a subprocess, and the ratio;
- each estimator per sample on a recorded 1 kHz log through its batch API;
- wall time of ``vestim run paper`` warm (cache filled) and cold (an empty numba cache, so
  compilation included).
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

#: Repetitions of each measurement (the median is reported).
REPETITIONS = 5
#: Simulated seconds of the compiled plant+SMO measurement (full and --quick).
COMPILED_SECONDS = (1.0, 0.2)
#: Plant steps of the uncompiled measurement.
UNCOMPILED_STEPS = (400, 100)

_UNCOMPILED = """
import dataclasses, time, sys
from vestim.scenarios import SCENARIOS
from vestim.simulation import run_scenario, PAPER_STEP
steps = int(sys.argv[1])
scenario = dataclasses.replace(SCENARIOS["paper"], duration=steps * PAPER_STEP)
started = time.perf_counter()
run_scenario(scenario, dt=PAPER_STEP, record_interval=PAPER_STEP)
print((time.perf_counter() - started) / (steps + 1))
"""


def machine() -> dict:
    """CPU model and core count."""
    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(), "machine": platform.machine()}


def _median(function, repetitions: int) -> float:
    return float(np.median([function() for _ in range(repetitions)]))


def plant_smo_ns_per_step(seconds: float, repetitions: int) -> float:
    import dataclasses

    from vestim.scenarios import SCENARIOS
    from vestim.simulation import PAPER_STEP, run_scenario

    scenario = dataclasses.replace(SCENARIOS["paper"], duration=seconds)
    run_scenario(dataclasses.replace(scenario, duration=0.01))  # load the compiled code

    def once():
        result = run_scenario(scenario, dt=PAPER_STEP)
        return result.wall_time / (round(seconds / PAPER_STEP) + 1)

    return 1e9 * _median(once, repetitions)


def uncompiled_ns_per_step(steps: int, repetitions: int) -> float:
    environment = dict(os.environ, NUMBA_DISABLE_JIT="1")

    def once():
        output = subprocess.run([sys.executable, "-c", _UNCOMPILED, str(steps)], capture_output=True, text=True, env=environment, check=True)
        return float(output.stdout.strip().splitlines()[-1])

    return 1e9 * _median(once, repetitions)


def estimator_ns_per_sample(repetitions: int) -> dict:
    from vestim.compare import measurement_rows_from_columns
    from vestim.estimators import ESTIMATORS
    from vestim.params import default_vehicle
    from vestim.scenarios import SCENARIOS
    from vestim.simulation import run_scenario

    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    rows = measurement_rows_from_columns(columns)
    vehicle = default_vehicle()
    result = {}
    for name, run in ESTIMATORS.items():
        run(vehicle, columns["t"][:50], rows[:50])

        def once(run=run):
            started = time.perf_counter()
            run(vehicle, columns["t"], rows)
            return (time.perf_counter() - started) / columns["t"].size

        result[name] = 1e9 * _median(once, repetitions)
    return result


def run_paper_wall(cold: bool, repetitions: int) -> float:
    with tempfile.TemporaryDirectory() as scratch:
        environment = dict(os.environ)

        def once():
            if cold:
                environment["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(dir=scratch)  # an empty cache: compile everything
            started = time.perf_counter()
            subprocess.run([sys.executable, "-m", "vestim", "run", "paper", "--out", os.path.join(scratch, "run")], capture_output=True, check=True, env=environment)
            return time.perf_counter() - started

        if not cold:
            once()  # fill the cache
        return _median(once, repetitions)


def run_bench(quick: bool = False, progress=print) -> dict:
    """All measurements; ``quick`` uses shorter runs and 1 repetition of the wall times."""
    index = 1 if quick else 0
    results = {"machine": machine(), "repetitions": REPETITIONS, "quick": quick}
    progress("plant + SMO, compiled ...")
    results["plant_smo_ns_per_step"] = plant_smo_ns_per_step(COMPILED_SECONDS[index], REPETITIONS)
    progress("plant + SMO, uncompiled (py_func) ...")
    results["plant_smo_uncompiled_ns_per_step"] = uncompiled_ns_per_step(UNCOMPILED_STEPS[index], REPETITIONS)
    results["compiled_speedup"] = results["plant_smo_uncompiled_ns_per_step"] / results["plant_smo_ns_per_step"]
    progress("estimators on a 1 kHz log ...")
    results["estimator_ns_per_sample"] = estimator_ns_per_sample(REPETITIONS)
    wall_repetitions = 1 if quick else REPETITIONS
    progress("vestim run paper, warm ...")
    results["run_paper_warm_s"] = run_paper_wall(False, wall_repetitions)
    progress("vestim run paper, cold ...")
    results["run_paper_cold_s"] = run_paper_wall(True, 1 if quick else 3)
    return results


def report(results: dict) -> str:
    m = results["machine"]
    e = results["estimator_ns_per_sample"]
    return "\n".join(
        [
            f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']} ({'quick' if results['quick'] else 'full'}, medians of {results['repetitions']})",
            "| measurement | value |",
            "|---|---|",
            f"| plant + SMO at the 5 us step, compiled | {results['plant_smo_ns_per_step']:.0f} ns/step |",
            f"| the same, uncompiled (py_func) | {results['plant_smo_uncompiled_ns_per_step']:.0f} ns/step ({results['compiled_speedup']:.0f}x slower) |",
            *[f"| {name} on a 1 kHz log, batch API | {value:.0f} ns/sample |" for name, value in e.items()],
            f"| `vestim run paper`, warm (cache filled) | {results['run_paper_warm_s']:.1f} s |",
            f"| `vestim run paper`, cold (empty numba cache) | {results['run_paper_cold_s']:.1f} s |",
        ]
    )


def bench_and_write(json_path=None, quick: bool = False, progress=print) -> str:
    results = run_bench(quick, progress)
    if json_path is not None:
        from vestim.io import write_json

        write_json(json_path, results)
    return report(results) + ("" if json_path is None else f"\nresults in {json_path}")


__all__ = ["bench_and_write", "machine", "report", "run_bench"]
