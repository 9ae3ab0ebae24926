"""Compile the generated C with the system compiler and run it from Python (tests and ``vestim bench``).

:func:`compile_library` builds a shared library of an estimator's C and a small harness that
runs the streaming step over a whole log; :class:`NativeEstimator` calls it through ctypes.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from vestim.errors import InputError
from vestim.layout import MEASUREMENT_FIELDS, MEASUREMENT_SIZE

#: The flags the generated C compiles with warning-free: ISO C99, -O2, no floating-point contraction.
STRICT_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off")
#: For speed on the machine that runs it: its instruction set (hardware fma, wide vectors) and a sqrt that
#: need not set errno (so the wheel loop vectorizes).  Neither changes a result: the C still equals the kernels.
FAST_FLAGS = STRICT_FLAGS + ("-march=native", "-fno-math-errno")

#: Runs the step over n samples; times the loop with the monotonic clock (POSIX).
HARNESS = """\
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "vestim_@NAME@.h"

unsigned long harness_state_size(void) { return (unsigned long)sizeof(vestim_@NAME@_state); }

void harness_init(vestim_@NAME@_state *state, const double *initial)
{
    vestim_@NAME@_init(state, &vestim_@NAME@_default_parameters, initial);
}

double harness_run(vestim_@NAME@_state *state, long count, const double *rows, const double *dts, double *out, int *status)
{
    struct timespec start, stop;
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (long k = 0; k < count; k += 1) {
        const double *row = rows + k * VESTIM_MEASUREMENT_SIZE;
        vestim_measurement measurement;
        vestim_estimate estimate;
@PACK@
        status[k] = vestim_@NAME@_step(state, &measurement, dts[k], &estimate);
        out[8 * k] = estimate.vx;
        out[8 * k + 1] = estimate.vy;
        out[8 * k + 2] = estimate.yaw_rate;
        out[8 * k + 3] = estimate.beta;
        out[8 * k + 4] = estimate.vx_std;
        out[8 * k + 5] = estimate.vy_std;
        out[8 * k + 6] = estimate.yaw_rate_std;
        out[8 * k + 7] = estimate.beta_std;
    }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    return (double)(stop.tv_sec - start.tv_sec) + 1e-9 * (double)(stop.tv_nsec - start.tv_nsec);
}
"""


def compiler(needed_by: str = "vestim") -> str:
    """The system C compiler (``$CC``, else ``cc``); an :class:`InputError` naming ``needed_by`` if there is none."""
    name = os.environ.get("CC", "cc")
    path = shutil.which(name)
    if path is None:
        raise InputError(f"{needed_by} needs a C compiler: no '{name}' on PATH (install gcc or set CC)")
    return path


def compile_files(sources, output: Path, include: Path, flags=STRICT_FLAGS, extra=()):
    """``cc flags -I include sources -o output extra -lm``; a compiler error is one :class:`InputError` line."""
    command = [compiler(), *flags, "-I", str(include), *map(str, sources), "-o", str(output), *extra, "-lm"]
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode != 0:
        first = next((line for line in completed.stderr.splitlines() if "error" in line), completed.stderr.strip()[:200])
        raise InputError(f"the C compiler failed on the generated code: {first}")


class NativeEstimator:
    """An estimator's generated C, compiled into a shared library, run over logs through ctypes."""

    def __init__(self, source, flags=STRICT_FLAGS):
        self.name = source.name
        self._directory = tempfile.TemporaryDirectory(prefix=f"vestim-{source.name}-")
        directory = Path(self._directory.name)
        for file_name, text in source.files.items():
            (directory / file_name).write_text(text)
        pack = "\n".join(f"        measurement.{field} = row[{index}];" for index, field in enumerate(MEASUREMENT_FIELDS))
        (directory / "harness.c").write_text(HARNESS.replace("@NAME@", source.name).replace("@PACK@", pack))
        library = directory / f"libvestim_{source.name}.so"
        c_file = directory / f"vestim_{source.name}.c"
        compile_files([c_file, directory / "harness.c"], library, directory, (*flags, "-fPIC", "-shared"))
        self._library = ctypes.CDLL(str(library))
        self._library.harness_state_size.restype = ctypes.c_ulong
        self._library.harness_run.restype = ctypes.c_double
        self._library.harness_run.argtypes = [ctypes.c_void_p, ctypes.c_long] + [ctypes.c_void_p] * 4
        self._library.harness_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        self._state = ctypes.create_string_buffer(self._library.harness_state_size())
        self.init()

    def init(self, initial=None):
        """``vestim_<name>_init`` with the default parameters; ``initial`` (vx, vy, r) or None."""
        self._initial = None if initial is None else np.ascontiguousarray(initial, dtype=float)
        self._library.harness_init(self._state, None if self._initial is None else self._initial.ctypes.data)

    def run(self, measurements, dts):
        """Step over every row of ``measurements`` (n, MEASUREMENT_SIZE) with the time steps ``dts`` (n,).

        Returns ``(estimates (n, 8): vx, vy, yaw_rate, beta, then their standard deviations; status (n,) int; seconds in the loop)``.
        """
        rows = np.ascontiguousarray(measurements, dtype=float).reshape(-1, MEASUREMENT_SIZE)
        dts = np.ascontiguousarray(dts, dtype=float)
        out = np.empty((rows.shape[0], 8))
        status = np.empty(rows.shape[0], dtype=np.intc)
        seconds = self._library.harness_run(self._state, rows.shape[0], rows.ctypes.data, dts.ctypes.data, out.ctypes.data, status.ctypes.data)
        return out, status, seconds

    def close(self):
        self._directory.cleanup()
