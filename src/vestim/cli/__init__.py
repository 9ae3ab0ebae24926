"""The ``vestim`` command line: thin click commands over the jobs of :mod:`vestim.jobs`."""

from vestim.cli.main import console_main, main

__all__ = ["console_main", "main"]
