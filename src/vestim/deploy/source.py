"""The Python source of a kernel, and whether it writes into arrays (the translator's order rule).

A kernel call is inlined before the statement that uses its result, so in C it runs before
the other operands of that statement are read; Python reads the operands left of the call
first.  That changes nothing unless the call writes into an array the statement also reads:
:func:`writes_arrays` says which kernels may, and the translator refuses such a call beside
an array read (:mod:`vestim.deploy.translate`).
"""

from __future__ import annotations

import ast
import builtins
import functools
import inspect
import math
import textwrap

from vestim.physics import fastmath

#: Calls that are not kernels and write nothing.
_PURE_CALLS = {fastmath.fused_multiply_add, fastmath.ieee_divide}


def kernel_source(function):
    """``(python function, its FunctionDef)`` of a kernel (a numba dispatcher's ``py_func``, or a Python function)."""
    function = getattr(function, "py_func", function)
    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    return function, tree.body[0]


def _resolved(node, names: dict):
    """The object a call's ``func`` node names (a global, or an attribute of one), or None."""
    if isinstance(node, ast.Name):
        return names[node.id] if node.id in names else getattr(builtins, node.id, None)
    if isinstance(node, ast.Attribute):
        base = _resolved(node.value, names)
        return None if base is None else getattr(base, node.attr, None)
    return None


def _stores_into_subscript(node) -> bool:
    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
    return any(isinstance(item, ast.Subscript) for target in targets for item in ast.walk(target))


@functools.lru_cache(maxsize=None)
def writes_arrays(function) -> bool:
    """True if the kernel may write into an array element or slice, itself or through a kernel it calls (unknown calls: True)."""
    function, definition = kernel_source(function)
    for node in (node for statement in definition.body for node in ast.walk(statement)):  # the body: not the decorators
        if isinstance(node, (ast.Assign, ast.AugAssign)) and _stores_into_subscript(node):
            return True
        if isinstance(node, ast.Call):
            callee = _resolved(node.func, function.__globals__)
            if callee is None:
                return True  # a parameter or a local: not known here
            if callee in _PURE_CALLS or getattr(callee, "__module__", None) in ("builtins", "math") or callee in vars(math).values():
                continue
            if (hasattr(callee, "py_func") or inspect.isfunction(callee)) and writes_arrays(callee):
                return True
    return False
