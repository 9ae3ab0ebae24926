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


# --- what Python and the C could disagree on: each case below either gives Python's result or is refused ---


def _swap_values(x, out):
    a, b = x[0], x[1]
    a, b = b, a
    out[0], out[1] = a, b
    out[2], out[3] = out[3], out[2]
    return a - b


def _nested_swap(x, out):
    a, b, c = x[0], x[1], x[2]
    a, (b, c) = c, (a, b)
    return a * 100.0 + b * 10.0 + c


def _tuple_keeps_values(x, out):
    a = x[0]
    pair = (a, 2.0)
    a = 3.0
    return pair[0] + a


def _int_becomes_double(x, out):
    total = 0
    for i in range(4):
        total = total + x[i]
    return total


def _range_stop_read_once(x, out):
    n = 3
    total = 0.0
    for i in range(n):
        n = n + 1
        total += 1.0
    return total + n


def _element_read_once_per_iteration(x, out):
    out[0], out[1], out[2] = 1.0, 2.0, 3.0
    total = 0.0
    for value in out[0:3]:
        out[1] = 100.0
        out[2] = 100.0
        total += value
    return total


def _counting_down(x, out):
    total = 0.0
    for i in range(3, -1, -1):
        total = total * 10.0 + x[i]
    return total


def _max_min_with_nan(x, out):
    out[0], out[1], out[2], out[3] = max(x[0], x[1]), max(x[1], x[0]), min(x[0], x[1]), min(x[1], x[0])
    return 0.0


def _assign_loop_variable(x, out):
    total = 0.0
    for i in range(4):
        i += 10
        total += i
    return total


def _loop_variable_after_loop(x, out):
    for value in x:
        pass
    return value  # noqa: F821


def _or_of_numbers(x, out):
    return x[0] or 5.0


def _integer_true_division_in_place(x, out):
    n = 7
    n /= 2
    return n


def _negative_run_time_index(x, out):
    total = 0.0
    for i in range(-2, 0):
        total += x[i]
    return total


def _writes(out):
    out[0] = 100.0
    return 1.0


def _read_then_call_that_writes(x, out):
    out[0] = 5.0
    return out[0] + _writes(out)


def _call_in_a_chained_comparison(x, out):
    return 1.0 if 5.0 < x[0] < _writes(out) else 0.0


AGREE = (_swap_values, _nested_swap, _tuple_keeps_values, _int_becomes_double, _range_stop_read_once, _element_read_once_per_iteration,
         _counting_down, _max_min_with_nan)  # fmt: skip
REFUSED = {
    _assign_loop_variable: "assignment to the loop variable i", _loop_variable_after_loop: "value is read after its loop",
    _or_of_numbers: "`and`/`or` of numbers", _integer_true_division_in_place: "an integer that turns into a double",
    _negative_run_time_index: "may be negative", _read_then_call_that_writes: "writes arrays beside an array read",
    _call_in_a_chained_comparison: "kernel call inside",
}  # fmt: skip


@pytest.mark.parametrize("function", AGREE, ids=lambda function: function.__name__)
def test_where_python_and_c_could_differ_they_agree(tmp_path, function):
    arguments = [Array("x", (4,), (1,), writable=False), Array("out", (4,), (1,))]
    emitter = Emitter()
    result = Translator(emitter).inline(function, arguments)
    code = (f"#include <math.h>\n{HELPERS if 'vestim_m' in emitter.text() else ''}\ndouble entry(const double *x, double *out)\n{{\n"
            f"    (void)x;\n    (void)out;\n{emitter.text()}\n    return (double)({result.code});\n}}\n")  # fmt: skip
    (tmp_path / "entry.c").write_text(code)
    compile_files([tmp_path / "entry.c"], tmp_path / "entry.so", tmp_path, ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC", "-shared"))
    entry = ctypes.CDLL(str(tmp_path / "entry.so")).entry
    entry.restype = ctypes.c_double
    for x in ([0.7, 1.5, 2.5, 20.0], [math.nan, 1.0, -3.0, 4.0]):
        x = np.array(x)
        expected_out, c_out = np.zeros(4), np.zeros(4)
        expected = float(function(x, expected_out))
        got = entry(x.ctypes.data_as(ctypes.c_void_p), c_out.ctypes.data_as(ctypes.c_void_p))
        assert got == expected or (math.isnan(got) and math.isnan(expected))
        np.testing.assert_array_equal(c_out, expected_out)


@pytest.mark.parametrize("function", list(REFUSED), ids=lambda function: function.__name__)
def test_where_they_would_differ_the_translation_is_refused(function):
    with pytest.raises(TranslationError, match=REFUSED[function]):
        Translator().inline(function, [Array("x", (4,), (1,), writable=False), Array("out", (4,), (1,))])
