"""The ``vestim`` command line's entry point: errors a user can cause print one line and exit with code 2."""

from __future__ import annotations

import os
import shlex
import sys
import warnings

import click

from vestim.cli.commands import cli
from vestim.errors import VestimError, VestimWarning, shown


#: What click raises for a command given without the arguments it needs to do anything (click >= 8.2).
NO_ARGUMENTS = getattr(click.exceptions, "NoArgsIsHelpError", ())


def fail(message: str) -> None:
    """Print ``vestim: error: message`` on one line (control characters escaped: :func:`vestim.errors.shown`) and exit with code 2."""
    click.echo(f"vestim: error: {shown(str(message).strip())}", err=True)
    sys.exit(2)


def _show(message, category, filename, lineno, file=None, line=None, _default=warnings.showwarning):
    """A :class:`VestimWarning` as one line ``vestim: warning: ...`` on stderr (control characters escaped); any other warning as Python shows it."""
    if issubclass(category, VestimWarning):
        click.echo(f"vestim: warning: {shown(str(message).strip())}", err=True)
    else:
        _default(message, category, filename, lineno, file, line)


def main(argv=None):
    """Entry point of the ``vestim`` console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("always", VestimWarning)
        warnings.showwarning = _show
        _main(argv)


def _main(argv):
    try:
        cli.main(args=argv, prog_name="vestim", standalone_mode=False, obj=shlex.join(["vestim", *argv]))
    except click.exceptions.Abort:
        click.echo("vestim: aborted", err=True)
        sys.exit(130)
    except NO_ARGUMENTS as error:  # `vestim` alone: the help, as click shows it
        error.show()
        sys.exit(2)
    except click.UsageError as error:  # a bad option or argument: one line, with where to look
        command = error.ctx.command_path if error.ctx is not None else "vestim"
        fail(f"{error.format_message()} (see {command} --help)")
    except click.ClickException as error:
        error.show()
        sys.exit(2 if error.exit_code in (1, 2) else error.exit_code)
    except VestimError as error:
        fail(str(error))
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        fail(f"{where}{error.strerror or error}")
    except KeyboardInterrupt:
        click.echo("vestim: interrupted", err=True)
        sys.exit(130)


def console_main() -> None:
    """The ``vestim`` console script and ``python -m vestim``: :func:`main`, then exit at once.

    Every file is written and every worker closed when :func:`main` returns, so the process
    exits without the interpreter's teardown (``os._exit``, about 0.5 s saved: see
    docs/performance.md).  An unexpected exception is left to the interpreter (its traceback).
    """
    try:
        main()
        code = 0
    except SystemExit as exiting:
        code = exiting.code if isinstance(exiting.code, int) else (0 if exiting.code is None else 1)
        if isinstance(exiting.code, str):
            print(exiting.code, file=sys.stderr)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (vestim scenarios | head -1) or stream
            pass
    os._exit(code)

