"""`vestim bench`: what the compiled kernels cost on this machine (medians of repetitions).

- plant + SMO per step on the `paper` scenario at the paper's 5 us step, compiled;
- the same steps run uncompiled (``NUMBA_DISABLE_JIT=1``: every kernel through its Python
  function), in a subprocess, and the ratio;
- each estimator per sample on a recorded 1 kHz log through its batch API;
- wall time of ``vestim run paper`` warm (cache filled) and cold (an empty numba cache, so
  compilation included);
- a profile, so that a step's cost can be read off its parts: one plant-model evaluation
  (:func:`vestim.physics.plant.input_derivative`), the eight tyre curves alone
  (:func:`vestim.physics.fastmath.magic_formula_lanes`), one observer step
  (:func:`vestim.estimators.smo.guarded_smo_step`), each in a loop where every evaluation
  starts from the previous one's result (a chain, as the RK4 stages and the observer's
  samples are: the CPU cannot overlap them), at an operating point of the paper scenario;
  and the simulation loop without the observer (it runs once a second), whose step is
  four chained plant evaluations plus the RK4 bookkeeping; with the observer, which runs
  in a second thread over the samples of the previous chunk (:mod:`vestim.simulation.loop`),
  a step costs the slower of the two.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit

from vestim.estimators.base import E_VX, E_VY, E_YAW_RATE
from vestim.estimators.smo import guarded_smo_step, smo_step
from vestim.physics.fastmath import fused_multiply_add, magic_formula_lanes
from vestim.physics.model import STATE_SIZE, unit_scratch
from vestim.physics.plant import input_derivative

#: Repetitions of each measurement (the median is reported).
REPETITIONS = 5
#: Simulated seconds of the compiled plant+SMO measurement (full: the whole paper scenario; --quick).
COMPILED_SECONDS = (15.0, 1.0)
#: Plant steps of the uncompiled measurement.
UNCOMPILED_STEPS = (400, 100)
#: Evaluations per profile loop (full and --quick).
PROFILE_EVALUATIONS = (1_000_000, 100_000)
#: Weight of the previous result in the next evaluation's input, which chains a profile
#: loop's evaluations without moving them off the operating point.
CHAIN_NUDGE = 1e-12
#: Time in the paper scenario of the profile's operating point [s] (in the first lane change).
PROFILE_TIME = 1.5
#: Latency of a fused multiply-add [cycles] on the Intel cores this runs on (Skylake to
#: Emerald Rapids): a chain of them measures the clock the profile ran at.
FMA_LATENCY_CYCLES = 4
#: Model evaluations per RK4 step, one after the other (each stage's state needs the previous stage's derivative).
RK4_STAGES = 4
#: Issue #4's target for a plant+SMO step at the paper's 5 us step [ns].
PLANT_SMO_TARGET_NS = 250.0
#: Fused multiply-adds per clock measurement.
CLOCK_OPERATIONS = 20_000_000
#: The uncompiled plant+SMO run in a subprocess (NUMBA_DISABLE_JIT=1); with argument ``plain``
#: the exact fused multiply-add of vestim.physics.fastmath (integer arithmetic, there only so that the
#: Python functions return the compiled bits) is replaced by ``a * b + c``, the cost plain
#: Python arithmetic has.
_UNCOMPILED = """
import dataclasses, time, sys
from vestim.simulation.scenarios import SCENARIOS
from vestim.simulation.loop import run_scenario, PAPER_STEP
if sys.argv[2] == "plain":
    from vestim.physics import fastmath
    fastmath.fused_multiply_add = lambda a, b, c: a * b + c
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


def _repeat(function, repetitions: int) -> list[float]:
    return [float(function()) for _ in range(repetitions)]


def _median(function, repetitions: int) -> float:
    return float(np.median(_repeat(function, repetitions)))


def plant_smo_ns_per_step(seconds: float, repetitions: int) -> list[float]:
    """ns per plant+SMO step of the paper scenario, one value per repetition."""
    import dataclasses

    from vestim.simulation.scenarios import SCENARIOS
    from vestim.simulation.loop import PAPER_STEP, run_scenario

    scenario = dataclasses.replace(SCENARIOS["paper"], duration=seconds)
    run_scenario(dataclasses.replace(scenario, duration=0.01))  # load the compiled code

    def once():
        result = run_scenario(scenario, dt=PAPER_STEP)
        return 1e9 * result.wall_time / (round(seconds / PAPER_STEP) + 1)

    return _repeat(once, repetitions)


def uncompiled_ns_per_step(steps: int, repetitions: int, fma: str = "exact") -> float:
    """ns per plant+SMO step with every kernel run as Python; ``fma="plain"``: see ``_UNCOMPILED``."""
    environment = dict(os.environ, NUMBA_DISABLE_JIT="1")

    def once():
        output = subprocess.run(
            [sys.executable, "-c", _UNCOMPILED, str(steps), fma], capture_output=True, text=True, env=environment, check=True
        )
        return float(output.stdout.strip().splitlines()[-1])

    return 1e9 * _median(once, repetitions)


def estimator_ns_per_sample(repetitions: int) -> dict:
    """Each estimator's ns per sample through its batch API: name -> one value per repetition."""
    from vestim.analysis.compare import measurement_rows_from_columns
    from vestim.estimators import ESTIMATORS
    from vestim.physics.params import default_vehicle
    from vestim.simulation.scenarios import SCENARIOS
    from vestim.simulation.loop import run_scenario

    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    rows = measurement_rows_from_columns(columns)
    vehicle = default_vehicle()
    result = {}
    for name, run in ESTIMATORS.items():
        run(vehicle, columns["t"][:50], rows[:50])

        def once(run=run):
            started = time.perf_counter()
            run(vehicle, columns["t"], rows)
            return 1e9 * (time.perf_counter() - started) / columns["t"].size

        result[name] = _repeat(once, repetitions)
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


@njit(cache=True, error_model="numpy")
def _plant_chain(vehicle, tyre, state, inputs, count):
    """``count`` plant-model evaluations, each at ``state`` nudged by the previous derivative."""
    unit = unit_scratch()
    rates = np.empty(STATE_SIZE)
    stage = state.copy()
    checksum = 0.0
    for _ in range(count):
        ax, _ = input_derivative(vehicle, tyre, stage, inputs, unit, rates)
        for i in range(STATE_SIZE):
            stage[i] = state[i] + CHAIN_NUDGE * rates[i]
        checksum += ax
    return checksum


@njit(cache=True, error_model="numpy")
def _curve_chain(slips, stiffness_b, shape_c, peak_d, curvature_e, count):
    """``count`` evaluations of the curves (one lane each), each at ``slips`` nudged by the previous forces."""
    lanes = slips.copy()
    out = np.empty(slips.shape[0])
    checksum = 0.0
    for _ in range(count):
        magic_formula_lanes(lanes, stiffness_b, shape_c, peak_d, curvature_e, out)
        for lane in range(lanes.shape[0]):
            lanes[lane] = slips[lane] + CHAIN_NUDGE * out[lane]
        checksum += out[0]
    return checksum


@njit(cache=True, error_model="numpy")
def _observer_chain(vehicle, tyre, gains, estimate, measurement, dt, count, guarded):
    """``count`` observer steps on one measurement, each from the previous estimate.

    ``guarded``: :func:`~vestim.estimators.smo.guarded_smo_step`, else
    :func:`~vestim.estimators.smo.smo_step` (the model evaluation and eqs 42-44 alone).
    """
    unit = unit_scratch()
    vx_hat, vy_hat, yaw_rate_hat = estimate[E_VX], estimate[E_VY], estimate[E_YAW_RATE]
    for _ in range(count):
        if guarded:
            vx_hat, vy_hat, yaw_rate_hat, _ = guarded_smo_step(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit)
        else:
            vx_hat, vy_hat, yaw_rate_hat = smo_step(vehicle, tyre, gains, vx_hat, vy_hat, yaw_rate_hat, measurement, dt, unit)
    return vx_hat + vy_hat + yaw_rate_hat


@njit(cache=True, error_model="numpy")
def _fma_chain(count, x):
    """``count`` fused multiply-adds, each waiting for the previous one (x stays near 1)."""
    for _ in range(count):
        x = fused_multiply_add(x, 0.5, 0.5)
    return x


def _operating_point():
    """Truth state, inputs, estimate and measurement row of the paper scenario at PROFILE_TIME."""
    import dataclasses

    from vestim.analysis.compare import measurement_rows_from_columns
    from vestim.physics.model import OMEGA, VX, VY, YAW_RATE, WHEELS
    from vestim.physics.plant import IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
    from vestim.simulation.scenarios import SCENARIOS
    from vestim.simulation.loop import run_scenario

    columns = run_scenario(dataclasses.replace(SCENARIOS["paper"], duration=PROFILE_TIME), dt=1e-4).columns
    last = {name: values[-1:] for name, values in columns.items()}
    state = np.empty(STATE_SIZE)
    state[VX], state[VY], state[YAW_RATE] = last["vx"][0], last["vy"][0], last["yaw_rate"][0]
    inputs = np.empty(INPUT_SIZE)
    inputs[IN_STEER] = last["steer"][0]
    for index, wheel in enumerate(WHEELS):
        state[OMEGA + index] = last[f"omega_{wheel}"][0]
        inputs[IN_TORQUE + index] = last[f"torque_{wheel}"][0]
        inputs[IN_MU + index] = last[f"mu_{wheel}"][0]
        inputs[IN_BRAKE + index] = last[f"brake_{wheel}"][0]
    estimate = np.array([last["vx_hat"][0], last["vy_hat"][0], last["yaw_rate_hat"][0]])
    return state, inputs, estimate, measurement_rows_from_columns(last)[0]


def profile(evaluations: int, repetitions: int) -> dict:
    """ns per chained evaluation of the plant model, the eight curves and the observer (with and
    without its guard); ns per step of the simulation loop without and with the observer; the clock."""
    import dataclasses

    from vestim.estimators.smo import gains_array
    from vestim.physics.model import LAT_B, LONG_B, LONG_C, LONG_D, LONG_E, kernel_parameters
    from vestim.physics.params import default_vehicle
    from vestim.simulation.scenarios import SCENARIOS
    from vestim.simulation.loop import PAPER_STEP, run_scenario

    state, inputs, estimate, measurement = _operating_point()
    params = kernel_parameters(default_vehicle())
    curves = LAT_B - LONG_B + 4  # the eight curves: LONG_x .. LAT_x + 3 are contiguous
    lanes = [params.tyre[first : first + curves] for first in (LONG_B, LONG_C, LONG_D, LONG_E)]
    slips = np.linspace(-0.1, 0.1, curves)
    gains = gains_array(SCENARIOS["paper"].gains)
    loops = {
        "plant_evaluation": lambda count: _plant_chain(params.vehicle, params.tyre, state, inputs, count),
        "eight_curves": lambda count: _curve_chain(slips, *lanes, count),
        "observer_step": lambda count: _observer_chain(params.vehicle, params.tyre, gains, estimate, measurement, PAPER_STEP, count, True),
        "unguarded_observer_step": lambda count: _observer_chain(
            params.vehicle, params.tyre, gains, estimate, measurement, PAPER_STEP, count, False
        ),
    }
    result = {}
    for name, loop in loops.items():
        loop(10)  # load the compiled code

        def once(loop=loop):
            started = time.perf_counter()
            loop(evaluations)
            return (time.perf_counter() - started) / evaluations

        result[f"{name}_ns"] = 1e9 * _median(once, repetitions)
    seconds = evaluations * PAPER_STEP / 4.0
    scenario = dataclasses.replace(SCENARIOS["paper"], duration=seconds)
    steps = round(seconds / PAPER_STEP) + 1
    _fma_chain(10, 1.0)

    def clock():
        started = time.perf_counter()
        _fma_chain(CLOCK_OPERATIONS, 1.0)
        return FMA_LATENCY_CYCLES * CLOCK_OPERATIONS / (time.perf_counter() - started) / 1e9

    # the simulation loop with and without the observer (it runs twice at 1 / seconds Hz),
    # alternately, so that the difference is not a change of the clock between the two
    plant_only, with_observer, clocks = [], [], []
    for _ in range(repetitions):
        clocks.append(clock())
        plant_only.append(run_scenario(scenario, dt=PAPER_STEP, observer_rate=1.0 / seconds).wall_time / steps)
        with_observer.append(run_scenario(scenario, dt=PAPER_STEP).wall_time / steps)
    result["plant_only_step_ns"] = 1e9 * float(np.median(plant_only))
    result["plant_smo_step_ns"] = 1e9 * float(np.median(with_observer))
    result["clock_ghz"] = float(np.median(clocks))
    return result


def run_bench(quick: bool = False, progress=print) -> dict:
    """All measurements; ``quick`` uses shorter runs and 1 repetition of the wall times."""
    index = 1 if quick else 0
    results = {"machine": machine(), "repetitions": REPETITIONS, "quick": quick}
    ranges = {}  # the lowest and highest repetition of each measurement with a target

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
    progress("profile ...")
    results["profile"] = profile(PROFILE_EVALUATIONS[index], REPETITIONS)
    wall_repetitions = 1 if quick else REPETITIONS
    progress("vestim run paper, warm ...")
    results["run_paper_warm_s"] = median("run_paper_warm_s", run_paper_wall(False, wall_repetitions))
    progress("vestim run paper, cold ...")
    results["run_paper_cold_s"] = median("run_paper_cold_s", run_paper_wall(True, 1 if quick else 3))
    results["ranges"] = ranges
    return results


def _profile_rows(results: dict) -> list[str]:
    """The profile as table rows: each composite cost next to the sum of its parts."""
    p = results["profile"]
    plant, observer, unguarded = p["plant_evaluation_ns"], p["observer_step_ns"], p["unguarded_observer_step_ns"]
    plant_only, full = p["plant_only_step_ns"], p["plant_smo_step_ns"]
    observer_in_loop = full - plant_only
    smo_batch = results["estimator_ns_per_sample"].get("smo", float("nan"))
    clock = p.get("clock_ghz", float("nan"))
    curves = p["eight_curves_ns"]

    def cycles(ns):
        return f"{ns:.0f} ns ({ns * clock:.0f} cycles)"

    return [
        f"| profile: clock (a chain of fused multiply-adds, {FMA_LATENCY_CYCLES} cycles each) | {clock:.2f} GHz |",
        f"| profile: one plant-model evaluation (chained, as RK4 stages are) | {cycles(plant)} |",
        f"| profile: its eight tyre curves alone (`magic_formula_lanes`, chained) | {cycles(curves)} |",
        f"| profile: one observer step (`guarded_smo_step`, chained) | {cycles(observer)} = {unguarded:.0f} ns "
        f"without the guard (`smo_step`: the model and eqs 42-44) {observer - unguarded:+.0f} ns |",
        f"| profile: RK4 step, plant only (observer at 1 Hz) | {plant_only:.0f} ns = 4 x {plant:.0f} ns evaluations {plant_only - 4 * plant:+.0f} ns |",
        f"| profile: floor of an RK4 step set by its tyre curves (each of the {RK4_STAGES} stages waits for its eight curves) | "
        f"{RK4_STAGES} x {curves:.0f} = {RK4_STAGES * curves:.0f} ns ({RK4_STAGES * curves / PLANT_SMO_TARGET_NS:.1f}x the "
        f"{PLANT_SMO_TARGET_NS:.0f} ns/step target) |",
        f"| profile: plant + SMO step (measured alternately with the plant-only step) | {full:.0f} ns = plant only {observer_in_loop:+.0f} ns: "
        f"the observer step ({observer:.0f} ns) runs in a second thread, beside the plant |",
        f"| profile: SMO batch API per sample | {smo_batch:.0f} ns = observer step {observer:.0f} ns {smo_batch - observer:+.0f} ns "
        "(the batch loop, input checks, status labels) |",
    ]


def report(results: dict) -> str:
    m = results["machine"]
    e = results["estimator_ns_per_sample"]
    ranges = results.get("ranges", {})  # absent in results written before ranges were kept

    def spread(key, digits=0):
        if key not in ranges:
            return ""
        low, high = ranges[key]
        return f" (repetitions {low:.{digits}f}-{high:.{digits}f})"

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
            *[f"| {name} on a 1 kHz log, batch API | {value:.0f} ns/sample{spread(f'{name}_ns_per_sample')} |" for name, value in e.items()],
            f"| `vestim run paper`, warm (cache filled) | {results['run_paper_warm_s']:.1f} s{spread('run_paper_warm_s', 1)} |",
            f"| `vestim run paper`, cold (empty numba cache) | {results['run_paper_cold_s']:.1f} s{spread('run_paper_cold_s', 1)} |",
            *(_profile_rows(results) if "profile" in results else []),
        ]
    )


def bench_and_write(json_path=None, quick: bool = False, progress=print) -> str:
    results = run_bench(quick, progress)
    if json_path is not None:
        from vestim.io.files import write_json

        write_json(json_path, results)
    return report(results) + ("" if json_path is None else f"\nresults in {json_path}")


__all__ = ["bench_and_write", "machine", "profile", "report", "run_bench"]
