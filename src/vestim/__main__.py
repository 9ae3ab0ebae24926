"""``python -m vestim`` runs the command line."""

from vestim.cli import main

main()
