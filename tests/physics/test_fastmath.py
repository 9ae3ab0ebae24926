"""vestim.physics.fastmath: atan and sin against libm and extended precision, the exact fma, the lanes kernel."""

import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from llvmlite import binding as llvm
from numba import njit

from vestim.physics import fastmath
from vestim.physics.fastmath import SIN_DOMAIN, atan, cos, fused_multiply_add, magic_formula_lanes, sin
from vestim.physics.tyre import magic_formula

#: The accuracy asked for: absolute where |result| < 1, relative elsewhere.
ABSOLUTE_AIM = 2e-16
RELATIVE_AIM = 4e-16
#: What the implementation reaches against extended precision (the docstrings' numbers, ~10 % margin).
ATAN_ABSOLUTE = 1.1e-16  # where |atan x| < 1
ATAN_RELATIVE = 1.7e-16  # where |atan x| >= 1
SIN_ABSOLUTE = 1.65e-16
COS_ABSOLUTE = 1.4e-16
#: Largest mean signed error over one reduction interval (measured: <= 1.1e-17, the fold pi - |x| beyond 3 pi/4).
BIAS_LIMIT = 1.5e-17
#: Largest difference allowed between the lanes kernel and vestim.physics.tyre.magic_formula.
MAGIC_FORMULA_TOLERANCE = 1e-14
EXTENDED_PRECISION = np.finfo(np.longdouble).nmant >= 63
needs_extended = pytest.mark.skipif(not EXTENDED_PRECISION, reason="numpy.longdouble is not x87 extended precision here")

SPECIAL = np.array([0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, -1e-200, 1e-8, 1.7976931348623157e308, -1.7976931348623157e308])


@njit(cache=True)
def _atan_all(values, out):
    for index in range(values.shape[0]):
        out[index] = atan(values[index])


@njit(cache=True)
def _sin_all(values, out):
    for index in range(values.shape[0]):
        out[index] = sin(values[index])


@njit(cache=True)
def _cos_all(values, out):
    for index in range(values.shape[0]):
        out[index] = cos(values[index])


@njit(cache=True)
def _compiled_fma(a, b, c):
    return fused_multiply_add(a, b, c)


def _apply(kernel, values):
    values = np.ascontiguousarray(values, dtype=np.float64)
    out = np.empty_like(values)
    kernel(values, out)
    return out


def _atan_grid():
    """Dense around every interval edge, uniform up to 10, log-spaced from subnormal to huge, both signs."""
    edges = [fastmath.ATAN_EDGE_1, fastmath.ATAN_EDGE_2, fastmath.ATAN_EDGE_3, fastmath.ATAN_EDGE_4, 1.0]
    near_edges = np.concatenate([edge + np.linspace(-1e-6, 1e-6, 2001) for edge in edges])
    magnitudes = np.concatenate([np.linspace(0.0, 10.0, 200_001), np.logspace(-323, 308, 50_001), near_edges, SPECIAL[SPECIAL > 0]])
    return np.concatenate([magnitudes, -magnitudes])


def _sin_grid():
    """Dense over |x| <= 5 pi/4, around the reduction edges, near 0 and near pi."""
    edges = [fastmath.QUARTER_PI, fastmath.HALF_PI_HEAD, fastmath.THREE_QUARTER_PI, math.pi]
    near_edges = np.concatenate([edge + np.linspace(-1e-6, 1e-6, 2001) for edge in edges])
    tiny = np.logspace(-323, -1, 20_001)
    magnitudes = np.concatenate([np.linspace(0.0, SIN_DOMAIN, 400_001), near_edges, tiny, math.pi - tiny[tiny > 1e-16]])
    return np.concatenate([magnitudes, -magnitudes])


def _assert_within_aim(result, reference, label):
    small = np.abs(reference) < 1.0
    absolute = np.abs(result - reference)
    assert absolute[small].max() <= ABSOLUTE_AIM, f"{label}: absolute error {absolute[small].max():.3g}"
    if (~small).any():
        relative = absolute[~small] / np.abs(reference[~small])
        assert relative.max() <= RELATIVE_AIM, f"{label}: relative error {relative.max():.3g}"


def test_atan_matches_libm_on_a_dense_grid():
    grid = _atan_grid()
    _assert_within_aim(_apply(_atan_all, grid), np.array([math.atan(value) for value in grid]), "atan")


def test_sin_matches_libm_on_a_dense_grid():
    grid = _sin_grid()
    _assert_within_aim(_apply(_sin_all, grid), np.array([math.sin(value) for value in grid]), "sin")


def test_cos_matches_libm_on_a_dense_grid():
    grid = _sin_grid()
    _assert_within_aim(_apply(_cos_all, grid), np.array([math.cos(value) for value in grid]), "cos")


@needs_extended
def test_atan_error_against_extended_precision():
    grid = _atan_grid()
    exact = np.arctan(grid.astype(np.longdouble))
    error = np.abs(_apply(_atan_all, grid).astype(np.longdouble) - exact)
    small = np.abs(exact) < 1
    assert float(error[small].max()) <= ATAN_ABSOLUTE
    assert float((error[~small] / np.abs(exact[~small])).max()) <= ATAN_RELATIVE


@needs_extended
def test_sin_error_against_extended_precision():
    grid = _sin_grid()
    error = np.abs(_apply(_sin_all, grid).astype(np.longdouble) - np.sin(grid.astype(np.longdouble)))
    assert float(error.max()) <= SIN_ABSOLUTE


@needs_extended
def test_cos_error_against_extended_precision():
    grid = _sin_grid()
    error = np.abs(_apply(_cos_all, grid).astype(np.longdouble) - np.cos(grid.astype(np.longdouble)))
    assert float(error.max()) <= COS_ABSOLUTE


@needs_extended
def test_sin_is_relatively_accurate_near_its_zeros():
    # near 0 and near pi the result is small: its relative error stays at an ulp or two
    tiny = np.logspace(-300, -3, 5001)
    for grid in (tiny, math.pi - tiny[tiny > 1e-15]):
        exact = np.sin(grid.astype(np.longdouble))
        relative = np.abs(_apply(_sin_all, grid).astype(np.longdouble) - exact) / np.abs(exact)
        assert float(relative.max()) <= 2.5e-16


@needs_extended
def test_reductions_add_no_bias():
    # the mean signed error over each reduction interval is far below an ulp: a wrong or
    # missing head/tail constant, or a biased polynomial, shifts it by ~1e-17 or more
    pieces = [(_atan_all, np.arctan, np.linspace(low, high, 100_001)[1:-1])
              for low, high in zip((0.0, fastmath.ATAN_EDGE_1, fastmath.ATAN_EDGE_2, fastmath.ATAN_EDGE_3),
                                   (fastmath.ATAN_EDGE_1, fastmath.ATAN_EDGE_2, fastmath.ATAN_EDGE_3, fastmath.ATAN_EDGE_4))]
    pieces.append((_atan_all, np.arctan, 1.0 / np.linspace(1e-4, 1.0 / fastmath.ATAN_EDGE_4, 100_001)[:-1]))
    sin_edges = (0.0, fastmath.QUARTER_PI, fastmath.HALF_PI_HEAD, fastmath.THREE_QUARTER_PI, math.pi, SIN_DOMAIN)
    pieces += [(_sin_all, np.sin, np.linspace(low, high, 100_001)[1:-1]) for low, high in zip(sin_edges[:-1], sin_edges[1:])]
    pieces += [(_cos_all, np.cos, np.linspace(low, high, 100_001)[1:-1]) for low, high in zip(sin_edges[:-1], sin_edges[1:])]
    for kernel, exact, grid in pieces:
        bias = float(np.mean(_apply(kernel, grid).astype(np.longdouble) - exact(grid.astype(np.longdouble))))
        assert abs(bias) <= BIAS_LIMIT, (kernel.__name__, grid[0], grid[-1], bias)


def test_atan_special_values():
    assert atan(math.inf) == math.pi / 2 and atan(-math.inf) == -math.pi / 2
    assert math.isnan(atan(math.nan)) and math.isnan(atan(-math.nan))
    assert math.copysign(1.0, atan(0.0)) == 1.0 and math.copysign(1.0, atan(-0.0)) == -1.0
    for tiny in (5e-324, -5e-324, 1e-310, 2.2250738585072014e-308, 1e-160):
        assert atan(tiny) == tiny  # atan x = x - x^3/3 + ...: x itself below ~1e-8
    assert atan(1.0) == math.pi / 4 and atan(1.7976931348623157e308) == math.pi / 2


def test_sin_special_values():
    assert math.isnan(sin(math.nan))
    assert sin(0.0) == 0.0 and math.copysign(1.0, sin(-0.0)) == -1.0
    assert sin(5e-324) == 5e-324 and sin(-1e-300) == -1e-300
    assert sin(math.pi) == math.sin(math.pi)  # 1.22e-16: pi minus its double
    assert sin(math.pi / 2) == 1.0 and sin(-math.pi / 2) == -1.0


def test_cos_special_values():
    assert math.isnan(cos(math.nan))
    assert cos(0.0) == 1.0 == cos(-0.0) and cos(5e-324) == 1.0
    assert cos(math.pi) == -1.0 and cos(math.pi / 2) == math.cos(math.pi / 2)  # 6.12e-17: pi/2 minus its double


@settings(max_examples=400, deadline=None, derandomize=True)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_atan_property_any_double(x):
    result, reference = atan(x), math.atan(x)
    bound = ABSOLUTE_AIM if abs(reference) < 1 else RELATIVE_AIM * abs(reference)
    assert abs(result - reference) <= bound
    assert math.copysign(1.0, result) == math.copysign(1.0, x)
    assert atan(-x) == -result  # odd
    assert result == atan.py_func(x)


@pytest.mark.parametrize(("kernel", "reference", "parity"), [(sin, math.sin, -1.0), (cos, math.cos, 1.0)], ids=["sin", "cos"])
@settings(max_examples=400, deadline=None, derandomize=True)
@given(x=st.floats(-SIN_DOMAIN, SIN_DOMAIN))
def test_sin_and_cos_properties_on_their_domain(kernel, reference, parity, x):
    result = kernel(x)
    assert abs(result - reference(x)) <= ABSOLUTE_AIM
    assert abs(result) <= 1.0
    assert kernel(-x) == parity * result  # sin odd, cos even
    assert result == kernel.py_func(x)


#: Run with NUMBA_DISABLE_JIT=1: every kernel as Python; prints the results as hex floats.
_UNCOMPILED = """
import sys
import numpy as np
from vestim.physics import fastmath
atan_inputs, sin_inputs, lanes = (np.array([float.fromhex(text) for text in line.split()]) for line in sys.stdin.read().splitlines())
out = np.empty(lanes.size // 5)
fastmath.magic_formula_lanes(*lanes.reshape(5, -1), out)
print(" ".join(fastmath.atan(value).hex() for value in atan_inputs))
print(" ".join(fastmath.sin(value).hex() for value in sin_inputs))
print(" ".join(value.hex() for value in out))
print(" ".join(fastmath.cos(value).hex() for value in sin_inputs))
"""


def test_compiled_equals_uncompiled_bit_for_bit():
    generator = np.random.default_rng(7)
    atan_inputs = np.concatenate([generator.uniform(-8, 8, 150), 10.0 ** generator.uniform(-300, 300, 50), SPECIAL, [math.inf, -math.inf]])
    sin_inputs = np.concatenate([generator.uniform(-SIN_DOMAIN, SIN_DOMAIN, 200), [0.0, -0.0, 5e-324]])
    lanes = np.stack([generator.uniform(-2, 2, 8), generator.uniform(1, 20, 8), generator.uniform(0.5, 1.9, 8), generator.uniform(0.5, 1.2, 8), generator.uniform(-3, 1, 8)])
    lines = (" ".join(float(value).hex() for value in values) for values in (atan_inputs, sin_inputs, lanes.reshape(-1)))
    environment = dict(os.environ, NUMBA_DISABLE_JIT="1")
    completed = subprocess.run([sys.executable, "-c", _UNCOMPILED], input="\n".join(lines), capture_output=True, text=True, env=environment, check=True)
    atan_python, sin_python, lanes_python, cos_python = ([float.fromhex(text) for text in line.split()] for line in completed.stdout.splitlines())
    lanes_compiled = np.empty(8)
    magic_formula_lanes(*lanes, lanes_compiled)
    checks = (
        (atan_inputs, _apply(_atan_all, atan_inputs), atan_python), (sin_inputs, _apply(_sin_all, sin_inputs), sin_python),
        (lanes[0], lanes_compiled, lanes_python), (sin_inputs, _apply(_cos_all, sin_inputs), cos_python),
    )  # fmt: skip
    for inputs, compiled, python in checks:
        for value, left, right in zip(inputs, compiled, python, strict=True):
            assert left.hex() == right.hex(), value  # the same bits, the sign of zero included


def test_fused_multiply_add_rounds_once():
    # (1 + 2^-30)(1 - 2^-30) - 1 = -2^-60 exactly; unfused, the product rounds to 1 and the result to 0
    a, b = 1.0 + 2.0**-30, 1.0 - 2.0**-30
    assert a * b - 1.0 == 0.0
    assert fused_multiply_add(a, b, -1.0) == -(2.0**-60) == _compiled_fma(a, b, -1.0)
    assert math.copysign(1.0, fused_multiply_add(-0.0, 1.0, -0.0)) == -1.0 == math.copysign(1.0, _compiled_fma(-0.0, 1.0, -0.0))
    assert fused_multiply_add(1e308, 10.0, -math.inf) == -math.inf == _compiled_fma(1e308, 10.0, -math.inf)
    assert fused_multiply_add(1e308, 10.0, 0.0) == math.inf == _compiled_fma(1e308, 10.0, 0.0)
    assert math.isnan(fused_multiply_add(math.inf, 0.0, 1.0)) and math.isnan(_compiled_fma(math.inf, 0.0, 1.0))
    generator = np.random.default_rng(11)
    for _ in range(300):
        a, b, c = generator.uniform(-2, 2, 3) * 10.0 ** generator.integers(-150, 150, 3)
        assert fused_multiply_add(a, b, c) == _compiled_fma(a, b, c)


def test_magic_formula_lanes_matches_libm_curves():
    generator = np.random.default_rng(2024)
    count = 200_000
    slips = generator.uniform(-50, 50, count)
    slips[: count // 2] = generator.uniform(-1, 1, count // 2)  # the usual range, half of the samples
    stiffness_b = generator.uniform(0.1, 40.0, count)
    shape_c = generator.uniform(0.01, 1.99, count)
    peak_d = generator.uniform(0.1, 1.5, count)
    curvature_e = generator.uniform(-20.0, 1.0, count)
    out = np.empty(count)
    magic_formula_lanes(slips, stiffness_b, shape_c, peak_d, curvature_e, out)
    reference = np.array([magic_formula(*lane) for lane in zip(slips[:2000], stiffness_b, shape_c, peak_d, curvature_e)])
    assert np.abs(out[:2000] - reference).max() <= MAGIC_FORMULA_TOLERANCE
    # all lanes, against the libm kernel run as a compiled loop
    libm_out = np.empty(count)
    _libm_lanes(slips, stiffness_b, shape_c, peak_d, curvature_e, libm_out)
    assert np.abs(out - libm_out).max() <= MAGIC_FORMULA_TOLERANCE
    eight = np.empty(8)  # and on eight lanes, the size of a vehicle (the vector loop plus no remainder)
    magic_formula_lanes(slips[:8], stiffness_b[:8], shape_c[:8], peak_d[:8], curvature_e[:8], eight)
    assert np.array_equal(eight, out[:8])


@njit(cache=True)
def _libm_lanes(slips, stiffness_b, shape_c, peak_d, curvature_e, out):
    for lane in range(slips.shape[0]):
        out[lane] = magic_formula(slips[lane], stiffness_b[lane], shape_c[lane], peak_d[lane], curvature_e[lane])


def _host_has(*features):
    host = llvm.get_host_cpu_features()
    return all(host.get(feature, False) for feature in features)


@pytest.mark.skipif(not _host_has("avx2", "fma"), reason="packed fma needs AVX2 and FMA")
def test_a_loop_over_the_magic_formula_vectorizes():
    # compiled afresh (inspection is off for cached code), with numba's default error model:
    # the kernels, inlined by LLVM (forceinline) with their own error model, must not bring a
    # division check or a call that stops the vectorizer
    def loop(slips, stiffness_b, shape_c, peak_d, curvature_e, out):
        for lane in range(slips.shape[0]):
            out[lane] = fastmath.magic_formula(slips[lane], stiffness_b[lane], shape_c[lane], peak_d[lane], curvature_e[lane])

    compiled = njit(cache=False)(loop)
    lanes = [np.linspace(-1, 1, 8), np.full(8, 10.0), np.full(8, 1.6), np.ones(8), np.zeros(8)]
    out = np.empty(8)
    compiled(*lanes, out)
    assembly = compiled.inspect_asm(compiled.signatures[0])
    packed = [line for line in assembly.splitlines() if "%ymm" in line or "%zmm" in line]
    assert any("vfmadd" in line and "pd" in line for line in packed)
    assert any("vdivpd" in line for line in packed)
    assert not re.search(r"\$(atan|sin|cos)\b|(atan|sin)@", assembly)  # no libm call
    expected = np.empty(8)
    magic_formula_lanes(*lanes, expected)
    assert np.array_equal(out, expected)
