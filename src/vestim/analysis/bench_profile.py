"""The profile of `vestim bench`: what a simulation step costs, part by part (medians of repetitions).

Measured, at an operating point of the ``paper`` scenario, each in a loop where every
evaluation starts from the previous one's result (a chain, as the RK4 stages and the
observer's samples are, so the CPU cannot overlap them):

- one plant-model evaluation (:func:`vestim.physics.plant.input_derivative`);
- the eight tyre curves alone (:func:`vestim.physics.fastmath.magic_formula_lanes`);
- one observer step (:func:`vestim.estimators.smo_equations.guarded_smo_step`, and
  :func:`~vestim.estimators.smo_equations.smo_step` without the guard).

Then the simulation loop at the paper's step without the observer (it runs once a second:
four chained plant evaluations plus the RK4 bookkeeping) and with it (the observer runs in a
second thread over the previous chunk's samples, :mod:`vestim.simulation.loop`, so a step
costs the slower of the two), measured alternately; and a clock estimate from a chain of
fused multiply-adds, which assumes their latency (:data:`FMA_LATENCY_CYCLES`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from numba import njit

from vestim.constants import COARSE_STEP, PAPER_STEP
from vestim.estimators import smo
from vestim.estimators.smo_equations import gains_array, guarded_smo_step, smo_step
from vestim.layout import E_VX, E_VY, E_YAW_RATE, IN_BRAKE, IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE, S_OMEGA, S_VX, S_VY, S_YAW_RATE, STATE_SIZE, WHEELS
from vestim.physics.fastmath import fused_multiply_add, magic_formula_lanes
from vestim.physics.model import LAT_B, LONG_B, LONG_C, LONG_D, LONG_E, kernel_parameters, unit_scratch
from vestim.physics.params import default_vehicle
from vestim.physics.plant import input_derivative
from vestim.pipeline.steps import scenario_rows, simulate
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import SCENARIOS

#: Evaluations per profile loop (full and --quick).
PROFILE_EVALUATIONS = (1_000_000, 100_000)
#: Weight of the previous result in the next evaluation's input, which chains a profile
#: loop's evaluations without moving them off the operating point.
CHAIN_NUDGE = 1e-12
#: Time in the paper scenario of the profile's operating point [s] (in the first lane change).
PROFILE_TIME = 1.5
#: Latency of a fused multiply-add [cycles] that the clock estimate assumes: a 4-cycle fused
#: multiply-add, as on Intel Skylake and later. On other cores the estimate (and the cycle
#: counts derived from it) is off by the ratio of their latency to this one.
FMA_LATENCY_CYCLES = 4
#: Fused multiply-adds per clock estimate.
CLOCK_OPERATIONS = 20_000_000
#: Model evaluations per RK4 step, one after the other (each stage's state needs the previous stage's derivative).
RK4_STAGES = 4
#: What the clock-estimate rows say about :data:`FMA_LATENCY_CYCLES`.
FMA_ASSUMPTION = f"assumes a {FMA_LATENCY_CYCLES}-cycle fused multiply-add, as on Intel Skylake and later"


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

    ``guarded``: :func:`~vestim.estimators.smo_equations.guarded_smo_step`, else
    :func:`~vestim.estimators.smo_equations.smo_step` (the model evaluation and eqs 42-44 alone).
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
    columns = simulate(dataclasses.replace(SCENARIOS["paper"], duration=PROFILE_TIME), dt=COARSE_STEP)
    last = {name: values[-1:] for name, values in columns.items()}
    state = np.empty(STATE_SIZE)
    state[S_VX], state[S_VY], state[S_YAW_RATE] = last["vx"][0], last["vy"][0], last["yaw_rate"][0]
    inputs = np.empty(INPUT_SIZE)
    inputs[IN_STEER] = last["steer"][0]
    for index, wheel in enumerate(WHEELS):
        state[S_OMEGA + index] = last[f"omega_{wheel}"][0]
        inputs[IN_TORQUE + index] = last[f"torque_{wheel}"][0]
        inputs[IN_MU + index] = last[f"mu_{wheel}"][0]
        inputs[IN_BRAKE + index] = last[f"brake_{wheel}"][0]
    estimate = np.array([last["vx_hat"][0], last["vy_hat"][0], last["yaw_rate_hat"][0]])
    return state, inputs, estimate, scenario_rows(last)[0]


def _clock_ghz() -> float:
    """Clock estimate [GHz] from a chain of fused multiply-adds; assumes FMA_LATENCY_CYCLES per operation."""
    started = time.perf_counter()
    _fma_chain(CLOCK_OPERATIONS, 1.0)
    return FMA_LATENCY_CYCLES * CLOCK_OPERATIONS / (time.perf_counter() - started) / 1e9


def profile(evaluations: int, repetitions: int) -> dict:
    """ns per chained evaluation of the plant model, the eight curves and the observer (with and
    without its guard); ns per step of the simulation loop without and with the observer; a clock estimate."""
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

        result[f"{name}_ns"] = 1e9 * float(np.median([once() for _ in range(repetitions)]))
    seconds = evaluations * PAPER_STEP / 4.0
    scenario = dataclasses.replace(SCENARIOS["paper"], duration=seconds)
    steps = round(seconds / PAPER_STEP) + 1
    _fma_chain(10, 1.0)
    # the simulation loop with and without the observer (it runs twice at 1 / seconds Hz),
    # alternately, so that the difference is not a change of the clock between the two
    plant_only, with_observer, clocks = [], [], []
    for _ in range(repetitions):
        clocks.append(_clock_ghz())
        plant_only.append(run_scenario(scenario, dt=PAPER_STEP, observer_rate=1.0 / seconds).wall_time / steps)
        with_observer.append(run_scenario(scenario, dt=PAPER_STEP).wall_time / steps)
    result["plant_only_step_ns"] = 1e9 * float(np.median(plant_only))
    result["plant_smo_step_ns"] = 1e9 * float(np.median(with_observer))
    result["clock_ghz"] = float(np.median(clocks))  # an estimate: see FMA_LATENCY_CYCLES
    return result


def profile_rows(results: dict) -> list[str]:
    """The profile as table rows: each composite cost next to the sum of its parts."""
    p = results["profile"]
    plant, observer, unguarded = p["plant_evaluation_ns"], p["observer_step_ns"], p["unguarded_observer_step_ns"]
    plant_only, full = p["plant_only_step_ns"], p["plant_smo_step_ns"]
    observer_in_loop = full - plant_only
    smo_batch = results["estimator_ns_per_sample"].get(smo.NAME, float("nan"))
    clock = p.get("clock_ghz", float("nan"))
    curves = p["eight_curves_ns"]

    def cycles(ns):
        return f"{ns:.0f} ns (~{ns * clock:.0f} cycles at the estimated clock)"

    return [
        f"| profile: estimated clock (a chain of fused multiply-adds; {FMA_ASSUMPTION}) | {clock:.2f} GHz |",
        f"| profile: one plant-model evaluation (chained, as RK4 stages are) | {cycles(plant)} |",
        f"| profile: its eight tyre curves alone (`magic_formula_lanes`, chained) | {cycles(curves)} |",
        f"| profile: one observer step (`guarded_smo_step`, chained) | {cycles(observer)} = {unguarded:.0f} ns "
        f"without the guard (`smo_step`: the model and eqs 42-44) {observer - unguarded:+.0f} ns |",
        f"| profile: RK4 step, plant only (observer at 1 Hz) | {plant_only:.0f} ns = {RK4_STAGES} x {plant:.0f} ns evaluations "
        f"{plant_only - RK4_STAGES * plant:+.0f} ns |",
        f"| profile: floor of an RK4 step set by its tyre curves (each of the {RK4_STAGES} stages waits for its eight curves) | "
        f"{RK4_STAGES} x {curves:.0f} = {RK4_STAGES * curves:.0f} ns |",
        f"| profile: plant + SMO step (measured alternately with the plant-only step) | {full:.0f} ns = plant only {observer_in_loop:+.0f} ns: "
        f"the observer step ({observer:.0f} ns) runs in a second thread, beside the plant |",
        f"| profile: SMO batch API per sample | {smo_batch:.0f} ns = observer step {observer:.0f} ns {smo_batch - observer:+.0f} ns "
        "(the batch loop, input checks, status labels) |",
    ]


__all__ = ["FMA_LATENCY_CYCLES", "PROFILE_EVALUATIONS", "profile", "profile_rows"]
