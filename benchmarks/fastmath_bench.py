"""Cost of the eight Magic Formula curves of a vehicle: libm against vestim.physics.fastmath.

    python benchmarks/fastmath_bench.py [--evaluations N]

Each measurement is one compiled loop of N evaluations of the eight curves of the
default vehicle (four longitudinal, four lateral, each with its own coefficients).  The
slips of evaluation ``i`` are row ``i mod SLIP_ROWS`` of a random table, so no result
is known at compile time, and every result is summed into a checksum that is returned,
so no evaluation can be dropped.  Reported: ns per evaluation of the eight curves,
median of REPETITIONS loops, for

- ``libm``: ``vestim.physics.tyre.magic_formula`` eight times (libm ``atan`` and ``sin``);
- ``lanes``: ``vestim.physics.fastmath.magic_formula_lanes`` over the eight lanes (arrays);
- ``lanes, 8 fixed``: the same kernel body over ``range(8)``, the lane count known
  at compile time (the shape a kernel with exactly eight curves would have).  LLVM does
  not vectorize it: below 16 known iterations it refuses a loop that needs run-time
  alias checks, so this row is the scalar cost of the fastmath curves.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from vestim.physics.fastmath import magic_formula as fast_magic_formula
from vestim.physics.fastmath import magic_formula_lanes
from vestim.physics.model import LONG_B, LONG_C, LONG_D, LONG_E, kernel_parameters
from vestim.physics.params import default_vehicle
from vestim.physics.tyre import magic_formula

#: Curves of one evaluation (four wheels, longitudinal and lateral).
LANES = 8
#: Rows of the slip table the loop cycles through.
SLIP_ROWS = 4096
#: Loops per measurement; the median is reported.
REPETITIONS = 5
#: Evaluations per loop unless --evaluations says otherwise.
EVALUATIONS = 1_000_000
#: Slip ranges of the table: longitudinal slip ratio and lateral sin(alpha).
SLIP_RATIO_RANGE = (-0.6, 0.6)
LATERAL_SLIP_RANGE = (-0.3, 0.3)
SEED = 2024


@njit(cache=True)
def libm_loop(slip_table, stiffness_b, shape_c, peak_d, curvature_e, evaluations):
    checksum = 0.0
    rows = slip_table.shape[0]
    for evaluation in range(evaluations):
        slips = slip_table[evaluation % rows]
        for lane in range(LANES):
            checksum += magic_formula(slips[lane], stiffness_b[lane], shape_c[lane], peak_d[lane], curvature_e[lane])
    return checksum


@njit(cache=True)
def lanes_loop(slip_table, stiffness_b, shape_c, peak_d, curvature_e, evaluations):
    checksum = 0.0
    rows = slip_table.shape[0]
    out = np.empty(stiffness_b.shape[0])
    for evaluation in range(evaluations):
        magic_formula_lanes(slip_table[evaluation % rows], stiffness_b, shape_c, peak_d, curvature_e, out)
        for lane in range(LANES):
            checksum += out[lane]
    return checksum


@njit(cache=True, error_model="numpy")
def _eight_fixed_lanes(slips, stiffness_b, shape_c, peak_d, curvature_e, out):
    for lane in range(LANES):
        out[lane] = fast_magic_formula(slips[lane], stiffness_b[lane], shape_c[lane], peak_d[lane], curvature_e[lane])


@njit(cache=True)
def fixed_lanes_loop(slip_table, stiffness_b, shape_c, peak_d, curvature_e, evaluations):
    checksum = 0.0
    rows = slip_table.shape[0]
    out = np.empty(LANES)
    for evaluation in range(evaluations):
        _eight_fixed_lanes(slip_table[evaluation % rows], stiffness_b, shape_c, peak_d, curvature_e, out)
        for lane in range(LANES):
            checksum += out[lane]
    return checksum


def vehicle_lanes():
    """B, C, D, E of the default vehicle's curves as four float64[8] (longitudinal fl..rr, lateral fl..rr).

    The kernel layout keeps each coefficient of the eight curves contiguous from ``LONG_x``.
    """
    tyre = kernel_parameters(default_vehicle()).tyre
    return tuple(np.ascontiguousarray(tyre[first : first + LANES]) for first in (LONG_B, LONG_C, LONG_D, LONG_E))


def slip_table(rows: int = SLIP_ROWS, seed: int = SEED) -> np.ndarray:
    generator = np.random.default_rng(seed)
    table = np.empty((rows, LANES))
    table[:, :4] = generator.uniform(*SLIP_RATIO_RANGE, size=(rows, 4))
    table[:, 4:] = generator.uniform(*LATERAL_SLIP_RANGE, size=(rows, 4))
    return table


def ns_per_evaluation(loop, arguments, evaluations: int) -> tuple[float, float]:
    loop(*arguments, 10)  # load or compile
    timings = []
    checksum = 0.0
    for _ in range(REPETITIONS):
        started = time.perf_counter()
        checksum = loop(*arguments, evaluations)
        timings.append(time.perf_counter() - started)
    return 1e9 * float(np.median(timings)) / evaluations, checksum


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", type=int, default=EVALUATIONS)
    evaluations = parser.parse_args().evaluations
    arguments = (slip_table(), *vehicle_lanes())
    print(f"{LANES} Magic Formula curves per evaluation, {evaluations} evaluations, median of {REPETITIONS}")
    results = {}
    for name, loop in (("libm", libm_loop), ("lanes", lanes_loop), ("lanes, 8 fixed", fixed_lanes_loop)):
        results[name] = ns_per_evaluation(loop, arguments, evaluations)
        print(f"{name:>15}: {results[name][0]:7.1f} ns per evaluation (checksum {results[name][1]:.12g})")
    print(f"speed-up of lanes over libm: {results['libm'][0] / results['lanes'][0]:.1f}x")


if __name__ == "__main__":
    main()
