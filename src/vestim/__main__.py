"""``python -m vestim`` runs the command line."""

from vestim.cli.commands import console_main

console_main()
