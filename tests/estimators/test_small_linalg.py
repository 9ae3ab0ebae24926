"""The filters' small-matrix linear algebra against numpy, and compiled against its Python form."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vestim.estimators.small_linalg import add_in_place, cholesky_lower, multiply, multiply_transposed, spd_inverse, symmetrize

matrices = st.integers(0, 2**31).map(lambda seed: np.random.default_rng(seed))


@settings(max_examples=100, deadline=None)
@given(rng=matrices, rows=st.integers(1, 4), inner=st.integers(1, 4), columns=st.integers(1, 4))
def test_products_equal_numpy(rng, rows, inner, columns):
    A, B, C = rng.normal(size=(rows, inner)), rng.normal(size=(inner, columns)), rng.normal(size=(columns, inner))
    out = np.empty((rows, columns))
    multiply(A, B, out)
    assert np.allclose(out, A @ B, rtol=1e-13, atol=1e-14)
    multiply_transposed(A, C, out)
    assert np.allclose(out, A @ C.T, rtol=1e-13, atol=1e-14)
    compiled = out.copy()
    multiply_transposed.py_func(A, C, out)
    assert np.array_equal(out, compiled)  # the compiled loop is the Python loop
    total = out.copy()
    add_in_place(total, out, -2.5)
    assert np.array_equal(total, out + out * -2.5)


@settings(max_examples=100, deadline=None)
@given(rng=matrices, size=st.integers(1, 4))
def test_cholesky_and_inverse_of_positive_definite_matrices(rng, size):
    root = rng.normal(size=(size, size))
    S = root @ root.T + 0.1 * np.eye(size)
    L = np.full((size, size), 7.0)  # stale contents must not survive
    assert cholesky_lower(S, L, 2.0)
    assert np.allclose(L, np.linalg.cholesky(2.0 * S), rtol=1e-12, atol=1e-13)
    inverse = np.empty((size, size))
    assert spd_inverse(S, L, inverse)
    assert np.allclose(inverse @ S, np.eye(size), atol=1e-9 * np.linalg.cond(S))
    compiled = inverse.copy()
    spd_inverse.py_func(S, L, inverse)
    assert np.array_equal(inverse, compiled)


@pytest.mark.parametrize("broken", [np.diag([1.0, -1.0, 1.0]), np.array([[1.0, 2.0], [2.0, 1.0]]), np.full((3, 3), np.nan), np.diag([1.0, np.inf])])
def test_not_positive_definite_is_said_and_its_inverse_is_nan(broken):
    scratch = np.zeros(broken.shape)
    assert not cholesky_lower(broken, scratch, 1.0)
    inverse = np.zeros(broken.shape)
    assert not spd_inverse(broken, scratch, inverse)
    assert np.isnan(inverse).all()


def test_symmetrize_takes_the_mean():
    P = np.array([[1.0, 2.0], [4.0, 3.0]])
    symmetrize(P)
    assert np.array_equal(P, np.array([[1.0, 3.0], [3.0, 3.0]]))
