"""Checks every boundary shares: reading TOML files, numbers, unknown keys, each with one-line errors.

Values are validated once, where they enter (a file, an argument); the messages name the
file, the table and the key, and each caller words what the value must be.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path

from vestim.errors import InputError, ParameterError, VestimError, shown


def parse_toml(text: str, where: str, error: type[VestimError] = InputError) -> dict:
    """Parse the TOML ``text``; ``where`` (already :func:`~vestim.errors.shown`) names it in the messages.

    Every TOML text vestim reads goes through here.  Raises ``error`` (a
    :class:`~vestim.errors.VestimError`) with a one-line message for invalid TOML, and for
    arrays or inline tables nested too deeply for the parser (which would otherwise end in
    a RecursionError).
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as failure:
        raise error(f"{where}: not valid TOML ({failure})") from None
    except RecursionError:
        raise error(f"{where}: nested too deeply (arrays or inline tables within each other beyond what the TOML reader follows)") from None


def read_toml(path: str | Path, what: str, error: type[VestimError] = InputError) -> dict:
    """Parse the TOML file ``path``; ``what`` names it in the messages (e.g. "vehicle file").

    Raises ``error`` (a :class:`~vestim.errors.VestimError`) with a one-line message for a
    missing, unreadable, non-UTF-8, invalid or too deeply nested file (:func:`parse_toml`).
    """
    path = Path(path)
    where = shown(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(f"{where}: {what} not found") from None
    except IsADirectoryError:
        raise error(f"{where}: is a directory, not a {what}") from None
    except UnicodeDecodeError:
        raise error(f"{where}: not a UTF-8 text file") from None
    except OSError as failure:
        raise error(f"{where}: cannot read ({failure.strerror})") from None
    return parse_toml(text, where, error)


def is_number(value) -> bool:
    """True for a finite real number (an int or a float, not a bool: TOML's ``true`` is no number)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def first_unknown(keys, known) -> str | None:
    """The first (in sorted order) of ``keys`` that is not in ``known``, or None."""
    unknown = sorted(set(keys) - set(known))
    return unknown[0] if unknown else None


def single_table(data: dict, path, name: str, expected: str, error: type[VestimError] = InputError) -> dict:
    """The table ``name`` of a file whose only top-level table it is (empty if absent).

    Anything else at the top level, or a ``name`` that is not a table, is an ``error``;
    ``expected`` says what the file should hold (e.g. "[spread.<quantity>] tables").
    """
    unknown = first_unknown(data, {name})
    if unknown is not None:
        raise error(f"{path}: unknown table or key '{unknown}' (expected {expected})")
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise error(f"{path}: '{name}' must be a table")
    return table


def positive_fields(settings, table: str) -> None:
    """Every field of the frozen dataclass ``settings`` a finite number > 0, stored as a float; else a :class:`ParameterError` naming ``table.field``."""
    for item in fields(settings):
        value = getattr(settings, item.name)
        if not is_number(value) or value <= 0.0:
            raise ParameterError(f"{table}.{item.name} must be a finite number > 0, got {value!r}")
        object.__setattr__(settings, item.name, float(value))
