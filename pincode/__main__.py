"""``python -m pincode`` runs the CLI."""

from pincode.cli import main

main()
