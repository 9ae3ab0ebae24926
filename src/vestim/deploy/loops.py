"""``for`` loops of the Python-to-C translator: over ``range`` with a constant step, or over a 1-D array.

Python evaluates a loop's bounds once and rebinds its name at each iteration; the C does the
same: the stop is computed once, an array's element is copied into a variable at the top of
the body, and the loop's name may not be assigned in the body (C's counter would change) nor
read after the loop (it is not declared there).
"""

from __future__ import annotations

import ast

from vestim.deploy.values import Array, Scalar, TranslationError, literal


def _is_range(node) -> bool:
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "range" and not node.keywords


def _range_header(translator, node, variable: str):
    """The C ``for`` header of ``range(...)`` and the loop variable's value (non-negative where the bounds say so)."""
    bounds = [translator.expression(argument) for argument in node.iter.args]
    if not 1 <= len(bounds) <= 3 or not all(isinstance(bound, Scalar) and bound.kind == "int" for bound in bounds):
        raise TranslationError(f"{translator.frame.where(node)}: range takes one to three integers")
    start, stop, step = (bounds + [None])[:3] if len(bounds) > 1 else (literal(0), bounds[0], None)
    step_value = 1 if step is None else step.value
    if not isinstance(step_value, int) or step_value == 0:
        raise TranslationError(f"{translator.frame.where(node)}: a range step must be a non-zero constant")
    if not stop.known:  # evaluated once, as Python does
        held = translator.declare("stop", "int")
        translator.emitter.emit(f"{held} = {stop.code};")
        stop = Scalar(held, "int", nonnegative=stop.nonnegative)
    stops_at_zero = stop.nonnegative or (stop.known and stop.value >= -1)
    nonnegative = start.nonnegative and (step_value > 0 or stops_at_zero)
    condition = "<" if step_value > 0 else ">"
    header = f"for (int {variable} = {start.code}; {variable} {condition} {stop.code}; {variable} += {step_value}) {{"
    return header, Scalar(variable, "int", nonnegative=nonnegative)


def translate_for(translator, node) -> None:
    """Emit a ``for`` statement (see the module docstring)."""
    frame, emitter = translator.frame, translator.emitter
    if node.orelse or not isinstance(node.target, ast.Name):
        raise TranslationError(f"{frame.where(node)}: only `for name in range(...)` or over a 1-D array, without `else`")
    name = node.target.id
    if name in frame.loop_names:
        raise TranslationError(f"{frame.where(node)}: a loop over {name} inside a loop over {name}")
    counter = emitter.fresh(name)
    element = None
    if _is_range(node.iter):
        header, binding = _range_header(translator, node, counter)
    else:
        array = translator.expression(node.iter)
        if not isinstance(array, Array) or len(array.shape) != 1:
            raise TranslationError(f"{frame.where(node)}: a loop over something other than range or a 1-D array")
        header = f"for (int {counter} = 0; {counter} < {array.shape[0]}; {counter} += 1) {{"
        element = (translator.declare(name, "double"), array.element_code([Scalar(counter, "int", nonnegative=True)]))
        binding = Scalar(element[0], "double")
    emitter.emit(header)
    if element is not None:
        emitter.emit(f"    {element[0]} = {element[1]};")  # read at the top of each iteration, as Python binds it
    frame.names[name] = binding
    frame.loop_names.add(name)
    frame.ended.discard(name)
    translator.nested(node.body)
    emitter.emit("}")
    frame.loop_names.discard(name)
    frame.names.pop(name, None)
    frame.ended.add(name)
