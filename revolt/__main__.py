"""``python -m revolt`` runs the command line."""

from revolt.cli import main

main()
