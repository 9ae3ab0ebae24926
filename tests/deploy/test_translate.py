"""The Python-to-C translator on small functions written here: the C returns what Python returns."""

from __future__ import annotations

import ctypes
import math
import shutil

import numpy as np
import pytest

from vestim.deploy.native import compile_files
from vestim.deploy.templates import HELPERS
from vestim.deploy.translate import Emitter, Translator
from vestim.deploy.values import Array, Scalar, TranslationError

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")

LIMIT = 0.5
COEFFICIENTS = (0.25, -1.5, 2.0)


def _distance(a, b):
    if a > b:
        return a - b, 1
    return b - a, 0


def _polynomial_at(x, column):
    return COEFFICIENTS[column] * x if len(COEFFICIENTS) == 3 else -1.0


def _kernel(x, count, out):
    total = 0.0
    flags = 0
    for i in range(count):
        distance, above = _distance(x[i], LIMIT)
        total += distance
        flags = flags | above
    out[0] = total
    out[1] = max(total, 1.0) + min(x[0], x[1])
    out[2] = math.sqrt(abs(x[2])) if x[2] < 0.0 else math.copysign(x[3], -1.0)
    for column in range(3):
        out[3] += _polynomial_at(x[column], column)
    a, b = x[4], x[5]
    a, b = b, a  # unpacking reads every right-hand side first
    out[4] = a - b
    out[5] = 1.0 if 0.0 <= x[6] <= 1.0 and not math.isnan(x[7]) else float(count) / 4
    return flags


def _views(A, out):
    B = A.T
    for i in range(B.shape[0]):
        for j in range(B.shape[1]):
            out[i, j] = B[i, j] * 2.0
    out[1, 1:] = A[0, 1:]
    for value in A[2, :]:
        if not value < 100.0:
            return False
    return True


def _compile(tmp_path, function, arguments, c_parameters, name="entry"):
    emitter = Emitter()
    result = Translator(emitter).inline(function, arguments)
    tables = "".join(f"static const double {table}[{len(values)}] = {{{', '.join(values)}}};\n" for table, values in emitter.tables.items())
    code = f"#include <math.h>\n{HELPERS if 'vestim_m' in emitter.text() else ''}\n{tables}\nint {name}({c_parameters})\n{{\n{emitter.text()}\n    return (int)({result.code});\n}}\n"
    (tmp_path / "entry.c").write_text(code)
    compile_files([tmp_path / "entry.c"], tmp_path / "entry.so", tmp_path, ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC", "-shared"))
    library = ctypes.CDLL(str(tmp_path / "entry.so"))
    getattr(library, name).restype = ctypes.c_int
    return getattr(library, name), code


def test_a_kernel_with_calls_loops_tuples_and_branches_returns_what_python_returns(tmp_path):
    arguments = [Array("x", (8,), (1,), writable=False), Scalar("count", "int"), Array("out", (6,), (1,))]
    entry, code = _compile(tmp_path, _kernel, arguments, "const double *x, int count, double *out")
    assert "goto" in code and "vestim_table_1" in code  # an early return, a run-time index into a constant tuple
    rng = np.random.default_rng(7)
    for trial in range(300):
        x = rng.normal(0.0, 2.0, 8)
        if trial % 5 == 0:
            x[7] = math.nan
        count = int(rng.integers(0, 9))
        expected_out, c_out = np.zeros(6), np.zeros(6)
        expected = _kernel(x, count, expected_out)
        got = entry(x.ctypes.data_as(ctypes.c_void_p), count, c_out.ctypes.data_as(ctypes.c_void_p))
        assert got == expected
        np.testing.assert_array_equal(c_out, expected_out)  # the same operations in the same order: the same bits


def test_views_transposes_slices_and_loops_over_rows(tmp_path):
    arguments = [Array("A", (3, 3), (3, 1), writable=False), Array("out", (3, 3), (3, 1))]
    entry, _ = _compile(tmp_path, _views, arguments, "const double *A, double *out")
    for scale in (1.0, 60.0):
        A = np.arange(9.0).reshape(3, 3) * scale
        expected_out, c_out = np.zeros((3, 3)), np.zeros((3, 3))
        expected = _views(A, expected_out[:, :])
        assert entry(A.ctypes.data_as(ctypes.c_void_p), c_out.ctypes.data_as(ctypes.c_void_p)) == int(expected)
        np.testing.assert_array_equal(c_out, expected_out)


def _with_while(x):
    while x > 1.0:
        x = x / 2.0
    return x


def _call_in_and(x):
    return x > 0.0 and _distance(x, 1.0)[1] == 1


def _unknown_name(x):
    return x + NOT_DEFINED  # noqa: F821


@pytest.mark.parametrize("function, message", [(_with_while, "While statements"), (_call_in_and, "inside `and`"), (_unknown_name, "unknown name NOT_DEFINED")])
def test_what_is_not_translated_is_refused_with_the_function_and_line(function, message):
    with pytest.raises(TranslationError, match=message) as error:
        Translator().inline(function, [Scalar("x", "double")])
    assert f"{function.__name__}, line" in str(error.value)
