"""Where the exported C keeps a kernel's arrays: members of the parameters and state structs.

A kernel's arguments are real Python objects (the arrays ``kernel_parameters`` and the
estimators' ``*_arguments`` build, their workspaces).  :class:`Storage` gives each array a member
of one C struct, named after where it sits (``work_update_S``), with its shape and its values,
and returns the translator value that points at it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vestim.deploy.values import Array, Pack, Scalar


@dataclass(frozen=True)
class Member:
    """One double array of a C struct: ``double name[size]``, in C (row-major) order."""

    name: str
    shape: tuple
    values: tuple  # flat, row-major

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1

    def declaration(self) -> str:
        extent = " x ".join(str(extent) for extent in self.shape) or "scalar"
        return f"double {self.name}[{self.size}];  /* {extent} */"


class Storage:
    """The members of one C struct, reached through the pointer expression ``pointer``."""

    def __init__(self, pointer: str, writable: bool):
        self.pointer = pointer
        self.writable = writable
        self.members: list[Member] = []

    def member(self, name: str) -> Member:
        for member in self.members:
            if member.name == name:
                return member
        raise KeyError(name)

    def bind(self, value, name: str, field_names=None):
        """The translator value of ``value`` (an array, a number, a tuple of them), stored as members named from ``name``."""
        if isinstance(value, np.ndarray):
            array = np.ascontiguousarray(value, dtype=float)
            self.add(Member(name, tuple(array.shape), tuple(float(item) for item in array.reshape(-1))))
            strides = tuple(int(stride) // 8 for stride in array.strides)
            return Array(f"{self.pointer}{name}", tuple(array.shape), strides, writable=self.writable)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            self.add(Member(name, (), (float(value),)))
            return Scalar(f"{self.pointer}{name}[0]", "double")
        if isinstance(value, tuple):
            names = getattr(value, "_fields", None) or field_names or tuple(str(index) for index in range(len(value)))
            return Pack(tuple(self.bind(item, f"{name}_{field}") for item, field in zip(value, names)), getattr(value, "_fields", None))
        raise TypeError(f"cannot store {type(value).__name__} {name!r} in a C struct")

    def add(self, member: Member):
        if any(existing.name == member.name for existing in self.members):
            raise ValueError(f"two members named {member.name}")
        self.members.append(member)

    def declarations(self, indent: str = "    ") -> str:
        return "\n".join(indent + member.declaration() for member in self.members)

    def initializer(self) -> str:
        """A C99 designated initializer of the struct with the members' values (exact: ``repr`` of each double)."""
        lines = []
        for member in self.members:
            values = ", ".join(_c_double(value) for value in member.values)
            lines.append(f"    .{member.name} = {{{values}}},")
        return "{\n" + "\n".join(lines) + "\n}"


def _c_double(value: float) -> str:
    if value != value or value in (float("inf"), float("-inf")):
        raise ValueError(f"a parameter is not finite: {value}")
    return repr(float(value))
