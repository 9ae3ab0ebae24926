"""``python -m vestim`` runs the command line."""

from vestim.cli import console_main

console_main()
