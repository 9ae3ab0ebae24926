"""What the Python-to-C translator (:mod:`vestim.deploy.translate`) computes with.

At translation time every Python value of a kernel is one of:

- :class:`Scalar`: a C expression of kind ``double`` or ``int`` (booleans are ``int``), and its
  Python value when it is known before run time (a module constant, a literal, a folded
  expression): a known value decides ``if`` and ``x if c else y`` at translation time, as
  numba's constant propagation does;
- :class:`Array`: a float64 array of static shape, as a C pointer, an offset and the strides (in
  elements): a slice, a row or a transpose is a new :class:`Array` on the same memory, as a
  numpy view is;
- :class:`Pack`: a tuple or namedtuple of values (a function's results, a workspace);
- :class:`Ref`: any other Python object (a module, a kernel, a builtin), resolved when it is
  called or its attribute is read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class TranslationError(Exception):
    """A construct the translator does not take (the message names the function and line)."""


@dataclass(frozen=True)
class Scalar:
    code: str  # a C expression
    kind: str  # "double" or "int"
    value: object = None  # its Python value when known at translation time, else None
    boolean: bool = False  # a truth value (a comparison, `not`, isfinite ...): C's 0 or 1 is Python's False or True
    nonnegative: bool = False  # an int known to be >= 0 (a run-time index must be: numba wraps negative ones, C does not)

    @property
    def known(self) -> bool:
        return self.value is not None


@dataclass(frozen=True)
class Array:
    base: str  # a C pointer expression, e.g. "state->P"
    shape: tuple  # static extents
    strides: tuple  # in elements
    offset: int = 0  # the static part of the offset from base
    terms: tuple = ()  # run-time parts of the offset: C expressions, already multiplied by their stride
    writable: bool = True

    def element_code(self, indices) -> str:
        """The C lvalue of the element at ``indices`` (one :class:`Scalar` per dimension)."""
        offset, terms = self.offset, list(self.terms)
        for index, extent, stride in zip(indices, self.shape, self.strides):
            if index.known:
                position = int(index.value) + (extent if index.value < 0 else 0)
                offset += position * stride
            else:
                terms.append(index.code if stride == 1 else f"{stride} * ({index.code})")
        parts = ([str(offset)] if offset or not terms else []) + terms
        return f"{self.base}[{' + '.join(parts)}]"

    def view(self, starts, shape, strides, indices=()) -> "Array":
        """A view: ``starts`` (static) per kept dimension, fixed ``indices`` (Scalars) for dropped ones."""
        offset, terms = self.offset, list(self.terms)
        for (dimension, index) in indices:
            stride = self.strides[dimension]
            if index.known:
                offset += (int(index.value) + (self.shape[dimension] if index.value < 0 else 0)) * stride
            else:
                terms.append(index.code if stride == 1 else f"{stride} * ({index.code})")
        for start, stride in starts:
            offset += start * stride
        return Array(self.base, tuple(shape), tuple(strides), offset, tuple(terms), self.writable)

    def transposed(self) -> "Array":
        return Array(self.base, self.shape[::-1], self.strides[::-1], self.offset, self.terms, self.writable)

    def same_memory(self, other) -> bool:
        return isinstance(other, Array) and (self.base, self.shape, self.strides, self.offset, self.terms) == (
            other.base, other.shape, other.strides, other.offset, other.terms
        )


@dataclass(frozen=True)
class Pack:
    items: tuple
    fields: tuple | None = None  # the field names of a namedtuple

    def field(self, name):
        if self.fields is None or name not in self.fields:
            raise TranslationError(f"no field {name!r} in {self.fields}")
        return self.items[self.fields.index(name)]


@dataclass(frozen=True)
class Ref:
    target: object


def literal(value) -> Scalar:
    """A Python number as a C literal that rounds to the same double (``repr`` is exact)."""
    if isinstance(value, bool):
        return Scalar("1" if value else "0", "int", int(value), boolean=True, nonnegative=True)
    if isinstance(value, int):
        return Scalar(str(value) if value >= 0 else f"({value})", "int", value, nonnegative=value >= 0)
    value = float(value)
    if math.isnan(value):
        return Scalar("NAN", "double", value)
    if math.isinf(value):
        return Scalar("INFINITY" if value > 0 else "(-INFINITY)", "double", value)
    text = repr(value)
    return Scalar(text if value >= 0 else f"({text})", "double", value)


def python_value(value):
    """A module-level Python object as a translator value: numbers as literals, tuples as packs."""
    if isinstance(value, (bool, int, float)):
        return literal(value)
    if isinstance(value, tuple):
        return Pack(tuple(python_value(item) for item in value), getattr(value, "_fields", None))
    return Ref(value)
