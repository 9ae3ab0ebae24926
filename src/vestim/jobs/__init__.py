"""The jobs behind the CLI subcommands: each validates, runs one study, writes its files atomically and returns a summary.

They take typed keyword arguments (paths, numbers, sensor models, spreads); parsing the
command line is the CLI's (:mod:`vestim.cli`).
"""
