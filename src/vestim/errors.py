"""Errors vestim raises on bad input.

Every error a user can cause is a :class:`VestimError` whose message is one line that
names the problem (file, key, column, row).  The CLI prints it and exits with code 2.
"""


class VestimError(Exception):
    """Base class of the errors a user can cause; the message is one line."""


class ParameterError(VestimError, ValueError):
    """A vehicle, tyre or observer parameter is missing, unknown or not physical."""


class InputError(VestimError, ValueError):
    """An input file or argument cannot be used."""


class VestimWarning(UserWarning):
    """Something in the input that vestim goes on with but the user should know (one line; the CLI prints it as ``vestim: warning: ...``)."""


def shown(text) -> str:
    """``text`` (a path or any user text) as it may stand in a one-line message: control characters escaped.

    A newline, tab or other control character in a file name would otherwise break the
    one-line rule of every error and warning; printable text (non-ASCII letters included)
    is kept as it is.
    """
    return "".join(character if character.isprintable() else repr(character)[1:-1] for character in str(text))
