"""Expressions of the Python-to-C translator: operators, subscripts, attributes and calls.

Each function takes the :class:`~vestim.deploy.translate.Translator` and an ``ast`` node and
returns a translator value (:mod:`vestim.deploy.values`).  Known operands are folded with
Python's own arithmetic, which rounds as the C does (IEEE 754 double, no contraction).
"""

from __future__ import annotations

import ast
import builtins
import inspect
import math
import operator

from vestim.deploy.source import writes_arrays
from vestim.deploy.values import Array, Pack, Ref, Scalar, TranslationError, literal, python_value
from vestim.physics import fastmath

#: C operators of the binary operators the kernels use.
BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.BitOr: "|", ast.BitAnd: "&"}
#: Augmented assignments (``x += y``): the same operators.
AUGMENTED = BINARY
#: Python's functions of the operators, to fold known operands.
FOLD = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv, ast.BitOr: operator.or_, ast.BitAnd: operator.and_}
COMPARE = {ast.Lt: ("<", operator.lt), ast.LtE: ("<=", operator.le), ast.Gt: (">", operator.gt), ast.GtE: (">=", operator.ge),
           ast.Eq: ("==", operator.eq), ast.NotEq: ("!=", operator.ne)}  # fmt: skip
#: Functions of ``math`` and what they are in C99 ``<math.h>``, with the kind of their result.
MATH = {math.sqrt: ("sqrt", "double"), math.copysign: ("copysign", "double"), math.isfinite: ("isfinite", "int"),
        math.isnan: ("isnan", "int"), math.fabs: ("fabs", "double")}  # fmt: skip


def expression(translator, node):
    """The translator value of an expression node."""
    handler = _HANDLERS.get(type(node))
    if handler is None:
        raise TranslationError(f"{translator.frame.where(node)}: {type(node).__name__} expressions are not translated")
    return handler(translator, node)


def _constant(translator, node):
    if isinstance(node.value, (bool, int, float)):
        return literal(node.value)
    raise TranslationError(f"{translator.frame.where(node)}: the constant {node.value!r}")


def _name(translator, node):
    return translator.lookup(node.id, node)


def _tuple(translator, node):
    return Pack(tuple(expression(translator, element) for element in node.elts))


def scalar(translator, value, node) -> Scalar:
    if not isinstance(value, Scalar):
        raise TranslationError(f"{translator.frame.where(node)}: a number is needed here, got {type(value).__name__}")
    return value


def _binary(translator, node):
    left = scalar(translator, expression(translator, node.left), node)
    right = scalar(translator, expression(translator, node.right), node)
    kind_of = type(node.op)
    if kind_of not in BINARY:
        raise TranslationError(f"{translator.frame.where(node)}: the operator {kind_of.__name__}")
    kind = "double" if "double" in (left.kind, right.kind) or kind_of is ast.Div else "int"
    if left.known and right.known:
        return literal(FOLD[kind_of](left.value, right.value))
    left_code = f"(double){left.code}" if kind_of is ast.Div and left.kind == "int" and right.kind == "int" else left.code
    nonnegative = kind == "int" and kind_of in (ast.Add, ast.Mult, ast.BitOr, ast.BitAnd) and left.nonnegative and right.nonnegative
    return Scalar(f"({left_code} {BINARY[kind_of]} {right.code})", kind, nonnegative=nonnegative)


def _unary(translator, node):
    operand = scalar(translator, expression(translator, node.operand), node)
    if isinstance(node.op, ast.Not):
        return literal(not operand.value) if operand.known else Scalar(f"(!{operand.code})", "int", boolean=True)
    if isinstance(node.op, ast.USub):
        return literal(-operand.value) if operand.known else Scalar(f"(-{operand.code})", operand.kind)
    if isinstance(node.op, ast.UAdd):
        return operand
    raise TranslationError(f"{translator.frame.where(node)}: the unary operator {type(node.op).__name__}")


def _boolean(translator, node):
    joiner = " && " if isinstance(node.op, ast.And) else " || "
    values = [scalar(translator, expression(translator, node.values[0]), node)]
    translator.conditional += 1  # the operands after the first may not be evaluated
    try:
        values += [scalar(translator, expression(translator, value), node) for value in node.values[1:]]
    finally:
        translator.conditional -= 1
    if not all(value.boolean for value in values):  # Python's `and`/`or` give an operand, C's 0 or 1: only truth values agree
        raise TranslationError(f"{translator.frame.where(node)}: `and`/`or` of numbers (compare them first, e.g. `x != 0.0`)")
    if all(value.known for value in values):
        result = all(value.value for value in values) if joiner == " && " else any(value.value for value in values)
        return literal(bool(result))
    return Scalar("(" + joiner.join(value.code for value in values) + ")", "int", boolean=True)


def _compare(translator, node):
    operands = [scalar(translator, expression(translator, item), node) for item in (node.left, node.comparators[0])]
    translator.conditional += 1  # `a < b < c`: c is evaluated only if a < b
    try:
        operands += [scalar(translator, expression(translator, item), node) for item in node.comparators[1:]]
    finally:
        translator.conditional -= 1
    parts, known = [], all(operand.known for operand in operands)
    result = True
    for (left, right), op in zip(zip(operands, operands[1:]), node.ops):
        if type(op) not in COMPARE:
            raise TranslationError(f"{translator.frame.where(node)}: the comparison {type(op).__name__}")
        symbol, function = COMPARE[type(op)]
        parts.append(f"{left.code} {symbol} {right.code}")
        if known:
            result = result and function(left.value, right.value)
    if known:
        return literal(bool(result))
    return Scalar("(" + " && ".join(parts) + ")", "int", boolean=True)


def _conditional(translator, node):
    test = scalar(translator, expression(translator, node.test), node)
    if test.known:
        return expression(translator, node.body if test.value else node.orelse)
    translator.conditional += 1
    try:
        body = scalar(translator, expression(translator, node.body), node)
        orelse = scalar(translator, expression(translator, node.orelse), node)
    finally:
        translator.conditional -= 1
    kind = "double" if "double" in (body.kind, orelse.kind) else "int"
    return Scalar(f"({test.code} ? {body.code} : {orelse.code})", kind, boolean=body.boolean and orelse.boolean)


def _attribute(translator, node):
    base = expression(translator, node.value)
    if isinstance(base, Ref):
        return python_value(getattr(base.target, node.attr))
    if isinstance(base, Array):
        if node.attr == "T":
            return base.transposed()
        if node.attr == "shape":
            return Pack(tuple(literal(extent) for extent in base.shape))
    if isinstance(base, Pack) and base.fields is not None:
        return base.field(node.attr)
    raise TranslationError(f"{translator.frame.where(node)}: the attribute {node.attr}")


def _subscript(translator, node):
    base = expression(translator, node.value)
    indices = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
    if isinstance(base, Pack):
        index = scalar(translator, expression(translator, indices[0]), node)
        if index.known:
            return base.items[index.value]
        if not all(isinstance(item, Scalar) and item.known for item in base.items):
            raise TranslationError(f"{translator.frame.where(node)}: a run-time index into a tuple of non-constants")
        kind = "double" if any(item.kind == "double" for item in base.items) else "int"
        _check_index(translator, index, node)
        return Scalar(f"{translator.emitter.table(base)}[{index.code}]", kind)
    if not isinstance(base, Array):
        raise TranslationError(f"{translator.frame.where(node)}: a subscript of {type(base).__name__}")
    return _array_subscript(translator, base, indices, node)


def _array_subscript(translator, array, indices, node):
    if len(indices) > len(array.shape):
        raise TranslationError(f"{translator.frame.where(node)}: {len(indices)} indices into a {len(array.shape)}-D array")
    if all(not isinstance(index, ast.Slice) for index in indices) and len(indices) == len(array.shape):
        values = [scalar(translator, expression(translator, index), node) for index in indices]
        for value in values:
            _check_index(translator, value, node)
        if not translator.storing:
            translator.counts.reads += 1
        return Scalar(array.element_code(values), "double")
    starts, shape, strides, fixed = [], [], [], []
    for dimension, extent in enumerate(array.shape):
        index = indices[dimension] if dimension < len(indices) else ast.Slice()
        if isinstance(index, ast.Slice):
            bounds = [None if bound is None else scalar(translator, expression(translator, bound), node) for bound in (index.lower, index.upper, index.step)]
            if any(bound is not None and not bound.known for bound in bounds) or bounds[2] is not None:
                raise TranslationError(f"{translator.frame.where(node)}: a slice needs constant bounds and no step")
            start, stop, _ = slice(*(None if bound is None else bound.value for bound in bounds)).indices(extent)
            starts.append((start, array.strides[dimension]))
            shape.append(max(stop - start, 0))
            strides.append(array.strides[dimension])
        else:
            fixed.append((dimension, _check_index(translator, scalar(translator, expression(translator, index), node), node)))
    return array.view(starts, shape, strides, fixed)


def _check_index(translator, index: Scalar, node) -> Scalar:
    """A run-time index must be an int known to be >= 0: numba wraps a negative index, C reads before the array."""
    if index.kind != "int" or not (index.known or index.nonnegative):
        raise TranslationError(f"{translator.frame.where(node)}: a run-time index that may be negative or is not an integer")
    return index


def _call(translator, node):
    if node.keywords:
        raise TranslationError(f"{translator.frame.where(node)}: keyword arguments")
    callee = expression(translator, node.func)
    reads_before = translator.counts.reads
    arguments = [expression(translator, argument) for argument in node.args]
    reads_in_arguments = translator.counts.reads - reads_before
    if not isinstance(callee, Ref):
        raise TranslationError(f"{translator.frame.where(node)}: a call of {type(callee).__name__}")
    target = callee.target
    if target is fastmath.fused_multiply_add:
        a, b, c = (scalar(translator, argument, node) for argument in arguments)
        return Scalar(f"fma({a.code}, {b.code}, {c.code})", "double")
    if target is fastmath.ieee_divide:
        a, b = (scalar(translator, argument, node) for argument in arguments)
        return Scalar(f"({a.code} / {b.code})", "double")
    if target in MATH:
        name, kind = MATH[target]
        codes = ", ".join(scalar(translator, argument, node).code for argument in arguments)
        return Scalar(f"{name}({codes})", kind, boolean=kind == "int")
    if getattr(target, "__module__", None) == "builtins":
        return _builtin(translator, target, arguments, node)
    if hasattr(target, "py_func") or inspect.isfunction(target):
        if writes_arrays(target):
            translator.counts.writing_calls += 1
            translator.counts.reads_in_arguments += reads_in_arguments  # read before the call in Python and in C
        return translator.inline(target, arguments, node)
    raise TranslationError(f"{translator.frame.where(node)}: a call of {target!r}")


def _builtin(translator, target, arguments, node):
    if target is builtins.len:
        value = arguments[0]
        return literal(len(value.items) if isinstance(value, Pack) else value.shape[0])
    values = [scalar(translator, argument, node) for argument in arguments]
    if target is builtins.abs:
        if values[0].kind != "double":
            raise TranslationError(f"{translator.frame.where(node)}: abs of an integer")
        return literal(abs(values[0].value)) if values[0].known else Scalar(f"fabs({values[0].code})", "double")
    if target is builtins.float:
        return literal(float(values[0].value)) if values[0].known else Scalar(f"((double){values[0].code})", "double")
    if target in (builtins.max, builtins.min) and len(values) == 2:
        first, second = values
        if first.kind != "double" or second.kind != "double":
            raise TranslationError(f"{translator.frame.where(node)}: max/min of integers")
        name = "vestim_max" if target is builtins.max else "vestim_min"  # Python's rule, in the generated helpers
        return Scalar(f"{name}({first.code}, {second.code})", "double")
    raise TranslationError(f"{translator.frame.where(node)}: the builtin {getattr(target, '__name__', target)}")


def copy_loops(emitter, target: Array, source: Array):
    """``target[...] = source[...]`` as nested loops (arrays of one shape)."""
    indices = [emitter.fresh("index") for _ in target.shape]
    for index, extent in zip(indices, target.shape):
        emitter.emit(f"for (int {index} = 0; {index} < {extent}; {index} += 1) {{")
        emitter.depth += 1
    scalars = [Scalar(index, "int") for index in indices]
    emitter.emit(f"{target.element_code(scalars)} = {source.element_code(scalars)};")
    for _ in target.shape:
        emitter.depth -= 1
        emitter.emit("}")


_HANDLERS = {
    ast.Constant: _constant, ast.Name: _name, ast.Tuple: _tuple, ast.BinOp: _binary, ast.UnaryOp: _unary, ast.BoolOp: _boolean,
    ast.Compare: _compare, ast.IfExp: _conditional, ast.Attribute: _attribute, ast.Subscript: _subscript, ast.Call: _call,
}  # fmt: skip
