"""A restricted translator of vestim's compiled kernels from Python to C99.

The physics exists once, as the numba kernels' Python source.  This module reads that source
(``inspect.getsource`` of each kernel's ``py_func``) and writes the same arithmetic as C: the
C is generated, never typed by hand, and a test holds it to the numba kernels bit for bit.

How: every call of a kernel is inlined at translation time (as numba's ``inline="always"`` and
LLVM's ``alwaysinline`` do for the kernels today), so that every array has a static shape and
every view (a slice, a row, ``.T``) is an offset and strides; constants and ``len`` are folded,
and an ``if`` on a constant (``if guarded:``) keeps one branch.  A ``return`` inside an inlined
call assigns its result variables and jumps to the end of the call's block.  The operations are
written in the order Python gives them, each rounded to double as numba rounds it:
``fused_multiply_add`` is C99 ``fma``, ``ieee_divide`` is ``/``, ``max``/``min`` keep Python's
rule (the first argument unless the second is strictly greater / smaller), and the code must be
compiled without floating-point contraction (``-ffp-contract=off``; ISO C modes default to it).

The subset: functions of numbers, arrays and tuples; ``for`` over ``range`` or a 1-D array;
``if``/``elif``/``else``; assignments, tuple unpacking, augmented assignments, slice copies;
arithmetic, comparisons (chained too), ``and``/``or``/``not``, conditional expressions; calls
of kernels, of ``math`` functions, ``abs``, ``max``, ``min``, ``len``, ``float``.  Anything else
raises :class:`~vestim.deploy.values.TranslationError` naming the function and line.  Its
limits are in ``docs/deploy.md``.
"""

from __future__ import annotations

import ast
import inspect
import itertools

from vestim.deploy import operations
from vestim.deploy.loops import translate_for
from vestim.deploy.source import kernel_source
from vestim.deploy.values import Array, Pack, Ref, Scalar, TranslationError, python_value


class Emitter:
    """Lines of C with indentation, and the names and tables the translation made."""

    def __init__(self):
        self.lines = []
        self.depth = 1
        self.counter = itertools.count(1)
        self.tables = {}  # the C name of a constant table -> its values
        self.results = set()  # the result variables of inlined calls: assigned once, before they are read

    def emit(self, line: str):
        self.lines.append("    " * self.depth + line)

    def fresh(self, name: str) -> str:
        return f"{name.strip('_') or 'v'}_{next(self.counter)}"

    def placeholder(self) -> int:
        self.lines.append(None)
        return len(self.lines) - 1

    def fill(self, index: int, lines):
        self.lines[index] = "\n".join(lines) if lines else ""

    def table(self, pack: Pack) -> str:
        values = tuple(item.code for item in pack.items)
        for name, existing in self.tables.items():
            if existing == values:
                return name
        name = f"vestim_table_{len(self.tables) + 1}"
        self.tables[name] = values
        return name

    def text(self) -> str:
        return "\n".join(line for line in self.lines if line)


class Frame:
    """One inlined call: its local names, its C variables and where its results go."""

    def __init__(self, function, node, emitter: Emitter):
        self.function = function
        self.node = node
        self.first_line = inspect.getsourcelines(function)[1]
        self.globals = function.__globals__
        self.names = {}
        self.variables = {}  # C name -> kind
        self.label = emitter.fresh("end")
        self.result = None  # the returned value's shape: a Scalar or a Pack of result variables
        self.jumped = False
        stores = [target.id for target in ast.walk(node) if isinstance(target, ast.Name) and isinstance(target.ctx, ast.Store)]
        self.single = {name for name in stores if stores.count(name) == 1}  # names assigned once: a constant stays one
        self.loop_names = set()  # the names of the loops being translated: not assignable
        self.ended = set()  # the names of finished loops: not readable (C has no such variable there)

    def where(self, node) -> str:
        return f"{self.function.__module__}.{self.function.__name__}, line {self.first_line + getattr(node, 'lineno', 1) - 1}"


class Counts:
    """What one statement's expressions did: array elements read, calls of kernels that write arrays, the reads in their arguments."""

    def __init__(self):
        self.reads = 0
        self.writing_calls = 0
        self.reads_in_arguments = 0


class Translator:
    """Translates one entry kernel, called with given values, into the statements of a C function body."""

    def __init__(self, emitter: Emitter | None = None):
        self.emitter = emitter or Emitter()
        self.frames = []
        self.conditional = 0  # > 0 inside a branch of an `and`, `or` or conditional expression
        self.counts = Counts()
        self.storing = False  # translating an assignment's target: a subscript there is not a read

    # --- calls ---
    def inline(self, function, arguments, node=None):
        """Inline ``function(*arguments)``: emit its body, return its result value."""
        emitter = self.emitter
        if self.conditional:
            raise TranslationError(f"{self.frame.where(node)}: a kernel call inside `and`/`or`/`x if c else y` is not translated")
        function, definition = kernel_source(function)
        parameters = [argument.arg for argument in definition.args.args]
        if len(parameters) != len(arguments) or definition.args.vararg or definition.args.kwonlyargs:
            raise TranslationError(f"{function.__name__} takes {len(parameters)} arguments, called with {len(arguments)}")
        frame = Frame(function, definition, emitter)
        results_at = emitter.placeholder()
        emitter.emit("{")
        emitter.depth += 1
        locals_at = emitter.placeholder()
        assigned = {target.id for target in ast.walk(definition) if isinstance(target, ast.Name) and isinstance(target.ctx, ast.Store)}
        self.frames.append(frame)
        for name, value in zip(parameters, arguments):
            if isinstance(value, Scalar) and (name in assigned or not (value.known or value.code.isidentifier())):
                variable = self.declare(name, value.kind)
                emitter.emit(f"{variable} = {value.code};")
                value = Scalar(variable, value.kind)
            frame.names[name] = value
        self.block(definition.body)
        self.frames.pop()
        emitter.fill(locals_at, ["    " * emitter.depth + f"{kind} {name} = 0;" for name, kind in frame.variables.items()])
        if frame.jumped:
            emitter.emit(f"{frame.label}: ;")
        emitter.emit("".join(f"(void){name}; " for name in frame.variables).strip() or ";")
        emitter.depth -= 1
        emitter.emit("}")
        result = frame.result if frame.result is not None else Pack(())
        variables = list(_result_variables(result))
        emitter.fill(results_at, ["    " * emitter.depth + f"{kind} {name} = 0;" for name, kind in variables])
        if variables:
            emitter.emit(" ".join(f"(void){name};" for name, _ in variables))  # a result the caller may not read
        return _strip_kinds(result)

    @property
    def frame(self) -> Frame:
        return self.frames[-1]

    def declare(self, name: str, kind: str) -> str:
        variable = self.emitter.fresh(name)
        self.frame.variables[variable] = kind
        return variable

    # --- statements ---
    def block(self, statements):
        for statement in statements:
            self.statement(statement)

    def statement(self, node):
        handler = getattr(self, f"_{type(node).__name__}", None)
        if handler is None:
            raise TranslationError(f"{self.frame.where(node)}: {type(node).__name__} statements are not translated")
        outer, self.counts = self.counts, Counts()
        handler(node)
        if self.counts.writing_calls and self.counts.reads > self.counts.reads_in_arguments:
            raise TranslationError(
                f"{self.frame.where(node)}: a call of a kernel that writes arrays beside an array read: Python reads the array first, the C after the call"
            )
        self.counts = outer

    def _Expr(self, node):
        if isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            return  # a docstring
        value = self.expression(node.value)
        if isinstance(value, Scalar) and not value.known and "(" in value.code:
            self.emitter.emit(f"(void){value.code};")

    def _Pass(self, node):
        pass

    def _Break(self, node):
        self.emitter.emit("break;")

    def _Continue(self, node):
        self.emitter.emit("continue;")

    def _Assign(self, node):
        value = self.expression(node.value)
        for target in node.targets:
            self.assign(target, value, node)

    def _AugAssign(self, node):
        operator = operations.AUGMENTED.get(type(node.op))
        if operator is None:
            raise TranslationError(f"{self.frame.where(node)}: augmented {type(node.op).__name__} is not translated")
        current = self.expression(ast.Name(node.target.id, ast.Load()) if isinstance(node.target, ast.Name) else node.target)
        value = self.expression(node.value)
        if not (isinstance(current, Scalar) and isinstance(value, Scalar)) or current.known:
            raise TranslationError(f"{self.frame.where(node)}: augmented assignment of a non-variable")
        if isinstance(node.target, ast.Name) and node.target.id in self.frame.loop_names:
            raise TranslationError(f"{self.frame.where(node)}: assignment to the loop variable {node.target.id}")
        if current.kind == "int" and (value.kind == "double" or isinstance(node.op, ast.Div)):
            raise TranslationError(f"{self.frame.where(node)}: an integer that turns into a double (write `x = x / y` with x a float)")
        self.emitter.emit(f"{current.code} {operator}= {value.code};")

    def _If(self, node):
        test = self.expression(node.test)
        if test.known:
            self.block(node.body if test.value else node.orelse)
            return
        self.emitter.emit(f"if ({test.code}) {{")
        self.nested(node.body)
        if node.orelse:
            self.emitter.emit("} else {")
            self.nested(node.orelse)
        self.emitter.emit("}")

    def nested(self, statements):
        self.emitter.depth += 1
        self.block(statements)
        self.emitter.depth -= 1

    def _For(self, node):
        translate_for(self, node)

    def _Return(self, node):
        frame = self.frame
        value = self.expression(node.value) if node.value is not None else Pack(())
        if frame.result is None:
            frame.result = _result_slots(value, self.emitter)
        _store_result(frame.result, value, self.emitter, frame.where(node))
        self.emitter.emit(f"goto {frame.label};")
        frame.jumped = True

    # --- assignment targets ---
    def assign(self, target, value, node):
        frame = self.frame
        if isinstance(target, ast.Tuple):
            if not isinstance(value, Pack) or len(value.items) != len(target.elts):
                raise TranslationError(f"{frame.where(node)}: cannot unpack into {len(target.elts)} names")
            items = [self.temporary(item) for item in value.items]  # every right-hand side before any left-hand side
            for element, item in zip(target.elts, items):
                self.assign(element, item, node)
        elif isinstance(target, ast.Name):
            self.assign_name(target.id, value, node)
        elif isinstance(target, ast.Subscript):
            self.storing = True
            try:
                place = self.expression(target)
            finally:
                self.storing = False
            self.store(place, value, node)
        else:
            raise TranslationError(f"{frame.where(node)}: assignment to {type(target).__name__}")

    def temporary(self, value):
        """A copy of a value about to be bound, unless nothing can change it before it is read (a constant, a call's result)."""
        if isinstance(value, Pack):
            return Pack(tuple(self.temporary(item) for item in value.items), value.fields)
        if not isinstance(value, Scalar) or value.known or value.code in self.emitter.results:
            return value
        variable = self.declare("item", value.kind)
        self.emitter.emit(f"{variable} = {value.code};")
        return Scalar(variable, value.kind, boolean=value.boolean)

    def assign_name(self, name, value, node):
        frame = self.frame
        if name == "_":
            return
        if name in frame.loop_names:
            raise TranslationError(f"{frame.where(node)}: assignment to the loop variable {name}")
        frame.ended.discard(name)
        current = frame.names.get(name)
        if isinstance(value, Scalar) and value.known and current is None and name in frame.single:
            frame.names[name] = value  # e.g. `n = x.shape[0]`: known at translation time, folded where it is used
            return
        if isinstance(value, Scalar):
            if not (isinstance(current, Scalar) and current.code in frame.variables):
                if current is not None and not isinstance(current, Scalar):
                    raise TranslationError(f"{frame.where(node)}: {name} was an array or a tuple and becomes a number")
                current = Scalar(self.declare(name, value.kind), value.kind)
            if frame.variables[current.code] == "int" and value.kind == "double":
                frame.variables[current.code] = "double"
            self.emitter.emit(f"{current.code} = {value.code};")
            frame.names[name] = Scalar(current.code, frame.variables[current.code], boolean=value.boolean)
        elif current is None or current == value:
            frame.names[name] = self.temporary(value)  # an array, a tuple (its numbers copied) or a reference: no C variable
        else:
            raise TranslationError(f"{frame.where(node)}: {name} is bound to two different arrays or tuples")

    def store(self, target, value, node):
        if isinstance(target, Scalar):
            if not isinstance(value, Scalar):
                raise TranslationError(f"{self.frame.where(node)}: an array stored into one element")
            self.emitter.emit(f"{target.code} = {value.code};")
        elif isinstance(target, Array) and isinstance(value, Array) and value.shape == target.shape:
            operations.copy_loops(self.emitter, target, value)
        else:
            raise TranslationError(f"{self.frame.where(node)}: a slice assignment needs an array of the same shape")

    # --- expressions ---
    def expression(self, node):
        return operations.expression(self, node)

    def lookup(self, name, node):
        frame = self.frame
        if name in frame.names:
            return frame.names[name]
        if name in frame.ended:
            raise TranslationError(f"{frame.where(node)}: {name} is read after its loop")
        if name in frame.globals:
            return python_value(frame.globals[name])
        import builtins

        if hasattr(builtins, name):
            return Ref(getattr(builtins, name))
        raise TranslationError(f"{frame.where(node)}: unknown name {name}")


def _result_slots(value, emitter: Emitter):
    """Result variables of an inlined call shaped like its first returned value (kinds kept for the declarations)."""
    if isinstance(value, Scalar):
        name = emitter.fresh("result")
        emitter.results.add(name)
        return Scalar(name, value.kind)
    if isinstance(value, Pack):
        return Pack(tuple(_result_slots(item, emitter) for item in value.items), value.fields)
    return value  # an array or a reference: returned as it is, every return must give the same one


def _store_result(slots, value, emitter: Emitter, where: str):
    if isinstance(slots, Scalar):
        if not isinstance(value, Scalar):
            raise TranslationError(f"{where}: returns a number here and an array elsewhere")
        emitter.emit(f"{slots.code} = {value.code};")
        if value.kind == "double" and slots.kind == "int":
            object.__setattr__(slots, "kind", "double")
    elif isinstance(slots, Pack):
        if not isinstance(value, Pack) or len(value.items) != len(slots.items):
            raise TranslationError(f"{where}: returns tuples of different lengths")
        for slot, item in zip(slots.items, value.items):
            _store_result(slot, item, emitter, where)
    elif not (slots == value or (isinstance(slots, Array) and slots.same_memory(value))):
        raise TranslationError(f"{where}: returns different arrays")


def _result_variables(result):
    if isinstance(result, Scalar):
        yield result.code, result.kind
    elif isinstance(result, Pack):
        for item in result.items:
            yield from _result_variables(item)


def _strip_kinds(result):
    """The result as values the caller reads (the result variables, unknown at translation time)."""
    if isinstance(result, Scalar):
        return Scalar(result.code, result.kind)
    if isinstance(result, Pack):
        return Pack(tuple(_strip_kinds(item) for item in result.items), result.fields)
    return result
