"""`vestim bench`: what vestim's compiled kernels cost on this machine (medians of repetitions).

Measured:

- ns per plant + SMO step of the ``paper`` scenario at the paper's 5 us step, compiled;
- the same steps uncompiled (``NUMBA_DISABLE_JIT=1``, every kernel through its Python
  function) in a subprocess, and the ratio to the compiled cost;
- ns per sample of each model-based estimator (the registry's role ``estimator``) through
  its batch API on the paper scenario's 1 kHz rows;
- ns per sample of the streaming step of each exported estimator's generated C (``vestim export c``),
  compiled with the system compiler at ``-O2`` and with ``-O2 -march=native -fno-math-errno``,
  on the same rows (skipped without a C compiler);
- wall seconds of ``vestim run paper``, warm (numba cache filled) and cold (an empty cache:
  compilation included);
- the profile of a step (:mod:`vestim.analysis.bench_profile`).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from vestim.analysis.bench_profile import PROFILE_EVALUATIONS, profile, profile_rows
from vestim.constants import COARSE_STEP, PAPER_STEP
from vestim.estimators import estimators, get
from vestim.io.files import write_json
from vestim.estimators.friction import ESTIMATED_SUFFIX
from vestim.estimators.offsets import OffsetCompensator
from vestim.estimators.safety_net import NetOutputs, SafetyNet
from vestim.estimators.smo import NAME as SMO_NAME
from vestim.physics.adaptation import DEFAULT_FRICTION
from vestim.physics.params import default_vehicle
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

#: Repetitions of each measurement (the median is reported).
REPETITIONS = 5
#: Simulated seconds of the compiled plant+SMO measurement (full: the whole paper scenario; --quick).
COMPILED_SECONDS = (15.0, 1.0)
#: Plant steps of the uncompiled measurement.
UNCOMPILED_STEPS = (400, 100)
#: Samples each estimator runs before it is timed (loads its compiled code).
WARM_UP_SAMPLES = 50
#: The uncompiled plant+SMO run in one subprocess (NUMBA_DISABLE_JIT=1), timed ``repetitions`` times
#: after one untimed step (the imports inside the functions); with argument ``plain`` the exact fused
#: multiply-add of vestim.physics.fastmath (integer arithmetic, there only so that the Python functions
#: return the compiled bits) is replaced by ``a * b + c``, the cost plain Python arithmetic has.
_UNCOMPILED = """
import dataclasses, time, sys
from vestim.constants import PAPER_STEP
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.loop import run_scenario
if sys.argv[2] == "plain":
    from vestim.physics import fastmath
    fastmath.fused_multiply_add = lambda a, b, c: a * b + c
steps, repetitions = int(sys.argv[1]), int(sys.argv[3])
run_scenario(dataclasses.replace(SCENARIOS["paper"], duration=PAPER_STEP), dt=PAPER_STEP, record_interval=PAPER_STEP)
scenario = dataclasses.replace(SCENARIOS["paper"], duration=steps * PAPER_STEP)
for _ in range(repetitions):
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


def _repeat(function, repetitions: int) -> list[float]:
    return [float(function()) for _ in range(repetitions)]


def plant_smo_ns_per_step(seconds: float, repetitions: int) -> list[float]:
    """ns per plant+SMO step of the paper scenario, one value per repetition."""
    scenario = dataclasses.replace(SCENARIOS["paper"], duration=seconds)
    run_scenario(dataclasses.replace(scenario, duration=0.01))  # load the compiled code

    def once():
        result = run_scenario(scenario, dt=PAPER_STEP)
        return 1e9 * result.wall_time / (round(seconds / PAPER_STEP) + 1)

    return _repeat(once, repetitions)


def uncompiled_ns_per_step(steps: int, repetitions: int, fma: str = "exact") -> float:
    """ns per plant+SMO step with every kernel run as Python (the median of ``repetitions``, one process); ``fma="plain"``: see ``_UNCOMPILED``."""
    environment = dict(os.environ, NUMBA_DISABLE_JIT="1")
    output = subprocess.run([sys.executable, "-c", _UNCOMPILED, str(steps), fma, str(repetitions)], capture_output=True, text=True, env=environment, check=True)
    seconds_per_step = [float(line) for line in output.stdout.strip().splitlines()[-repetitions:]]
    return 1e9 * float(np.median(seconds_per_step))


@functools.lru_cache(maxsize=1)
def paper_log() -> tuple[np.ndarray, np.ndarray]:
    """The paper's drive at the coarse step as a 1 kHz log, simulated once for every measurement: ``(times, measurement rows)`` (read them, do not write)."""
    columns = simulate(SCENARIOS["paper"], dt=COARSE_STEP)
    return columns["t"], scenario_rows(columns)


def estimator_ns_per_sample(repetitions: int) -> dict:
    """Each model-based estimator's ns per sample through its batch API: name -> one value per repetition.

    An estimator that can estimate the friction is timed again doing so, as ``<name>+mu``.
    """
    times, rows = paper_log()
    vehicle = default_vehicle()
    result = {}
    for estimator in estimators("estimator"):
        for friction in (None, DEFAULT_FRICTION) if estimator.adapts_friction else (None,):
            estimator.run(vehicle, times[:WARM_UP_SAMPLES], rows[:WARM_UP_SAMPLES], None, None, friction)

            def once(estimator=estimator, friction=friction):
                started = time.perf_counter()
                estimator.run(vehicle, times, rows, None, None, friction)
                return 1e9 * (time.perf_counter() - started) / times.size

            result[estimator.name + ("" if friction is None else ESTIMATED_SUFFIX)] = _repeat(once, repetitions)
    return result


def offsets_ns_per_sample(repetitions: int) -> list[float]:
    """The sensor-offset compensator (``--offsets estimate``) over the paper's 1 kHz log: ns per sample, one value per repetition."""
    times, rows = paper_log()
    vehicle = default_vehicle()
    OffsetCompensator(vehicle).compensate(times[:WARM_UP_SAMPLES], rows[:WARM_UP_SAMPLES].copy())

    def once():
        work = rows.copy()
        started = time.perf_counter()
        OffsetCompensator(vehicle).compensate(times, work)
        return 1e9 * (time.perf_counter() - started) / times.size

    return _repeat(once, repetitions)


def c_step_ns_per_sample(repetitions: int) -> dict:
    """Each exported estimator's generated C step: ``{name: {flags: ns per sample per repetition}}``; {} without a compiler."""
    from vestim.deploy import exportable
    from vestim.deploy.c_export import generate_c
    from vestim.deploy.native import FAST_FLAGS, STRICT_FLAGS, NativeEstimator, compiler
    from vestim.errors import InputError
    from vestim.physics.params import default_vehicle_file

    try:
        compiler()
    except InputError:
        return {}
    times, rows = paper_log()
    dts = np.diff(times, prepend=times[0])
    result = {}
    for name in exportable():
        source = generate_c(default_vehicle_file(), name)
        result[name] = {}
        for label, flags in (("-O2", STRICT_FLAGS), ("-O2 -march=native -fno-math-errno", FAST_FLAGS)):
            native = NativeEstimator(source, flags)

            def once(native=native):
                native.init()
                return 1e9 * native.run(rows, dts)[2] / rows.shape[0]

            result[name][label] = _repeat(once, repetitions)
            native.close()
    return result


def run_paper_wall(cold: bool, repetitions: int) -> list[float]:
    """Wall seconds of ``vestim run paper`` in a subprocess, one value per repetition."""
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
        return _repeat(once, repetitions)


def safety_net_ns_per_sample(repetitions: int) -> list[float]:
    """The safety net (on by default in ``vestim estimate``) after the SMO over the paper's 1 kHz log: ns per sample, one value per repetition."""
    times, rows = paper_log()
    vehicle = default_vehicle()
    estimated = get(SMO_NAME).run(vehicle, times, rows)
    estimates = np.column_stack([estimated.vx, estimated.vy, estimated.yaw_rate])
    SafetyNet(vehicle).apply(times[:WARM_UP_SAMPLES], rows[:WARM_UP_SAMPLES], estimates[:WARM_UP_SAMPLES].copy(), NetOutputs.empty(WARM_UP_SAMPLES))

    def once():
        work, outputs = estimates.copy(), NetOutputs.empty(times.size)
        started = time.perf_counter()
        SafetyNet(vehicle).apply(times, rows, work, outputs)
        return 1e9 * (time.perf_counter() - started) / times.size

    return _repeat(once, repetitions)


def run_bench(quick: bool = False, progress=print) -> dict:
    """All measurements; ``quick`` uses shorter runs and 1 repetition of the wall times."""
    index = 1 if quick else 0
    results = {"machine": machine(), "repetitions": REPETITIONS, "quick": quick}
    ranges = {}  # the lowest and highest repetition of the measurements whose repetitions are kept

    def median(key, values):
        ranges[key] = [min(values), max(values)]
        return float(np.median(values))

    progress("plant + SMO, compiled ...")
    results["plant_smo_ns_per_step"] = median("plant_smo_ns_per_step", plant_smo_ns_per_step(COMPILED_SECONDS[index], REPETITIONS))
    progress("plant + SMO, uncompiled (py_func) ...")
    results["plant_smo_uncompiled_ns_per_step"] = uncompiled_ns_per_step(UNCOMPILED_STEPS[index], REPETITIONS, "plain")
    results["plant_smo_uncompiled_exact_fma_ns_per_step"] = uncompiled_ns_per_step(UNCOMPILED_STEPS[index], REPETITIONS, "exact")
    results["compiled_speedup"] = results["plant_smo_uncompiled_ns_per_step"] / results["plant_smo_ns_per_step"]
    results["compiled_speedup_exact_fma"] = results["plant_smo_uncompiled_exact_fma_ns_per_step"] / results["plant_smo_ns_per_step"]
    progress("estimators on a 1 kHz log ...")
    per_sample = estimator_ns_per_sample(REPETITIONS)
    results["estimator_ns_per_sample"] = {name: median(f"{name}_ns_per_sample", values) for name, values in per_sample.items()}
    results["offsets_ns_per_sample"] = median("offsets_ns_per_sample", offsets_ns_per_sample(REPETITIONS))
    results["safety_net_ns_per_sample"] = median("safety_net_ns_per_sample", safety_net_ns_per_sample(REPETITIONS))
    progress("generated C steps ...")
    results["c_step_ns_per_sample"] = {
        name: {label: median(f"{name}_c_{label}", values) for label, values in by_flags.items()} for name, by_flags in c_step_ns_per_sample(REPETITIONS).items()
    }
    progress("profile ...")
    results["profile"] = profile(PROFILE_EVALUATIONS[index], REPETITIONS)
    wall_repetitions = 1 if quick else REPETITIONS
    progress("vestim run paper, warm ...")
    results["run_paper_warm_s"] = median("run_paper_warm_s", run_paper_wall(False, wall_repetitions))
    progress("vestim run paper, cold ...")
    results["run_paper_cold_s"] = median("run_paper_cold_s", run_paper_wall(True, 1 if quick else 3))
    results["ranges"] = ranges
    return results


def report(results: dict) -> str:
    """The results of :func:`run_bench` as a Markdown table (results without ranges or a profile: those rows left out)."""
    m = results["machine"]
    e = results["estimator_ns_per_sample"]
    ranges = results.get("ranges", {})  # absent in results written before ranges were kept

    def spread(key, digits=0):
        if key not in ranges:
            return ""
        low, high = ranges[key]
        return f" (repetitions {low:.{digits}f}-{high:.{digits}f})"

    def ratio(name):
        base = name.removesuffix(ESTIMATED_SUFFIX)
        return f", {e[name] / e[base]:.2f}x {base}" if name != base and base in e else ""

    return "\n".join(
        [
            f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']} ({'quick' if results['quick'] else 'full'}, medians of {results['repetitions']})",
            "| measurement | value |",
            "|---|---|",
            f"| plant + SMO at the 5 us step, compiled (the observer in a second thread) | {results['plant_smo_ns_per_step']:.0f} ns/step"
            f"{spread('plant_smo_ns_per_step')} |",
            f"| the same, uncompiled (py_func; fastmath's fused multiply-add as `a * b + c`) | "
            f"{results['plant_smo_uncompiled_ns_per_step']:.0f} ns/step ({results['compiled_speedup']:.0f}x slower) |",
            f"| the same, uncompiled with the exact fused multiply-add (integer arithmetic, bit-equal to compiled) | "
            f"{results['plant_smo_uncompiled_exact_fma_ns_per_step']:.0f} ns/step ({results['compiled_speedup_exact_fma']:.0f}x slower) |",
            *[f"| {name} on a 1 kHz log, batch API{' (friction estimated)' if name.endswith(ESTIMATED_SUFFIX) else ''} | {value:.0f} ns/sample"
              f"{spread(f'{name}_ns_per_sample')}{ratio(name)} |" for name, value in e.items()],
            *([f"| the sensor-offset compensator (`--offsets estimate`), before any of them | {results['offsets_ns_per_sample']:.0f} ns/sample"
               f"{spread('offsets_ns_per_sample')} |"] if "offsets_ns_per_sample" in results else []),
            *([f"| the safety net (`vestim estimate`'s default), after any of them | {results['safety_net_ns_per_sample']:.0f} ns/sample"
               f"{spread('safety_net_ns_per_sample')} |"] if "safety_net_ns_per_sample" in results else []),
            *[f"| {name}, generated C step (`vestim export c`), cc {label} | {value:.0f} ns/sample{spread(f'{name}_c_{label}')} |"
              for name, by_flags in results.get("c_step_ns_per_sample", {}).items() for label, value in by_flags.items()],
            f"| `vestim run paper`, warm (cache filled) | {results['run_paper_warm_s']:.1f} s{spread('run_paper_warm_s', 1)} |",
            f"| `vestim run paper`, cold (empty numba cache) | {results['run_paper_cold_s']:.1f} s{spread('run_paper_cold_s', 1)} |",
            *(profile_rows(results) if "profile" in results else []),
        ]
    )


def bench_and_write(json_path=None, quick: bool = False, progress=print) -> str:
    """Run the bench; the report, and the results written as JSON to ``json_path`` if given."""
    results = run_bench(quick, progress)
    if json_path is not None:
        write_json(json_path, results)
    return report(results) + ("" if json_path is None else f"\nresults in {json_path}")


__all__ = ["bench_and_write", "machine", "profile", "report", "run_bench"]
