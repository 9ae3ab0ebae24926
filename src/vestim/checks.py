"""Reading the TOML files vestim takes (vehicle files, column maps, envelopes), with one-line errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

from vestim.errors import InputError, VestimError


def read_toml(path: str | Path, what: str, error: type[VestimError] = InputError) -> dict:
    """Parse the TOML file ``path``; ``what`` names it in the messages (e.g. "vehicle file").

    Raises ``error`` (a :class:`~vestim.errors.VestimError`) with a one-line message for a
    missing, unreadable, non-UTF-8 or invalid file.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file") from None
    except OSError as failure:
        raise error(f"{path}: cannot read ({failure.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as failure:
        raise error(f"{path}: not valid TOML ({failure})") from None
